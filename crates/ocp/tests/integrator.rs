//! Integration tests of the explicit Runge-Kutta integrators (`nanompc_ocp::integrator`): order of
//! convergence against a closed-form solution, exact sensitivities against finite differences of
//! the integrator itself, tableau validation and run-time dispatch.

mod common;
use common::assert_close;

use nanompc_ocp::{AnyErk, ButcherTableau, Erk, Integrator, Model, Real, Scalar};

// ---------------------------------------------------------------------------------------------
// Deterministic pseudo-random numbers (splitmix64).
// ---------------------------------------------------------------------------------------------

struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [a, b).
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

// ---------------------------------------------------------------------------------------------
// Models.
// ---------------------------------------------------------------------------------------------

/// Harmonic oscillator with a constant force: `x0' = x1`, `x1' = -x0 + u`.
///
/// With `y = x0 - u`: `y'' = -y`, so `x0(t) = u + (x0 - u) cos t + x1 sin t` and
/// `x1(t) = -(x0 - u) sin t + x1 cos t`.
struct Oscillator;

impl<T: Real> Model<T, 2, 1> for Oscillator {
    type Param = ();
    fn dynamics<S: Scalar<T>>(&self, x: &[S; 2], u: &[S; 1], _: &(), dx: &mut [S; 2]) {
        dx[0] = x[1];
        dx[1] = u[0] - x[0];
    }
    fn safe_input(&self, _: &()) -> [T; 1] {
        [T::ZERO]
    }
}

fn oscillator_exact(x: [f64; 2], u: f64, t: f64) -> [f64; 2] {
    let (s, c) = t.sin_cos();
    let y = x[0] - u;
    [u + y * c + x[1] * s, -y * s + x[1] * c]
}

/// A damped, forced pendulum: `x0' = x1`, `x1' = -(g/l) sin(x0) - d x1 + u0 x0`, NX = 2, NU = 1.
struct Pendulum;

#[derive(Clone, Copy, Debug)]
struct PendulumParam<T> {
    g_over_l: T,
    damping: T,
}

impl<T: Real> Model<T, 2, 1> for Pendulum {
    type Param = PendulumParam<T>;
    fn dynamics<S: Scalar<T>>(
        &self,
        x: &[S; 2],
        u: &[S; 1],
        p: &PendulumParam<T>,
        dx: &mut [S; 2],
    ) {
        dx[0] = x[1];
        dx[1] = -(x[0].sin() * p.g_over_l) - x[1] * p.damping + u[0] * x[0];
    }
    fn safe_input(&self, _: &PendulumParam<T>) -> [T; 1] {
        [T::ZERO]
    }
}

/// A 3-state, 2-input nonlinear model exercising every `Scalar` operation except division (whose
/// dual implementation multiplies by the reciprocal, so its value part is not bit-identical to a
/// plain division):
/// `x0' = x1 cos(x2)`, `x1' = -sin(x0) + u0 sqrt(1 + x2^2)`, `x2' = u1 - 0.5 x1 x2 + 0.1 x0^2`.
struct Unicycle;

impl<T: Real> Model<T, 3, 2> for Unicycle {
    type Param = ();
    fn dynamics<S: Scalar<T>>(&self, x: &[S; 3], u: &[S; 2], _: &(), dx: &mut [S; 3]) {
        dx[0] = x[1] * x[2].cos();
        dx[1] = -x[0].sin() + u[0] * (x[2] * x[2] + T::ONE).sqrt();
        dx[2] = u[1] - x[1] * x[2] * T::of(0.5) + x[0] * x[0] * T::of(0.1);
    }
    fn safe_input(&self, _: &()) -> [T; 2] {
        [T::ZERO; 2]
    }
}

// ---------------------------------------------------------------------------------------------
// 1. Order of convergence.
// ---------------------------------------------------------------------------------------------

/// Global error (Euclidean norm) of `steps` steps of tableau `tab` over `h = 1` on the oscillator.
fn oscillator_error<const S: usize>(tab: ButcherTableau<f64, S>, steps: usize) -> f64 {
    let x0 = [0.7, -0.3];
    let u = 0.4;
    let erk = Erk {
        tableau: tab,
        steps,
    };
    let x = erk.simulate(&Oscillator, &(), &x0, &[u], 1.0);
    let e = oscillator_exact(x0, u, 1.0);
    ((x[0] - e[0]).powi(2) + (x[1] - e[1]).powi(2)).sqrt()
}

fn check_order<const S: usize>(name: &str, tab: ButcherTableau<f64, S>, order: f64) {
    let errs: Vec<f64> = [8usize, 16, 32, 64]
        .iter()
        .map(|&n| oscillator_error(tab, n))
        .collect();
    println!("{name}: errors {errs:?}");
    for k in 0..3 {
        // The smallest error (RK4, 64 steps) is ~2e-10, four orders above the rounding of
        // 64 steps (~64 * 4 * eps ~ 1e-14), so rounding does not affect the observed order;
        // the guard below would catch a step count where it did.
        assert!(
            errs[k + 1] > 1e-12,
            "{name}: error {:e} at rounding level",
            errs[k + 1]
        );
        let observed = (errs[k] / errs[k + 1]).log2();
        // The leading error term gives exactly `order`; the next term changes the ratio by
        // O(step) = O(1/8), well inside +-0.2.
        assert!(
            (observed - order).abs() <= 0.2,
            "{name}: observed order {observed} between {} and {} steps (expected {order})",
            8 << k,
            16 << k
        );
    }
}

#[test]
fn order_of_convergence_on_harmonic_oscillator() {
    check_order("euler", ButcherTableau::euler(), 1.0);
    check_order("midpoint", ButcherTableau::midpoint(), 2.0);
    check_order("rk3", ButcherTableau::rk3(), 3.0);
    check_order("rk4", ButcherTableau::rk4(), 4.0);
}

#[test]
fn exact_solution_is_approached_by_rk4() {
    // Independent of the order estimate: RK4's global error is about T * dt^4 / 120 * |x| with
    // dt = 1/64, i.e. ~5e-10 on this problem (|x| ~ 1); 1e-8 leaves margin but catches any wrong
    // coefficient (the method would drop to first order: error ~ dt = 1.6e-2).
    let err = oscillator_error(ButcherTableau::rk4(), 64);
    assert!(err < 1e-8, "rk4 error {err:e}");
    // A single step is as inaccurate as expected, ~1/120 (measured 1e-3 .. 1e-2 range): this
    // guards against the simulation silently returning the exact flow or not moving at all.
    let err1 = oscillator_error(ButcherTableau::rk4(), 1);
    assert!(err1 > 1e-5 && err1 < 1e-2, "rk4 one-step error {err1:e}");
}

// ---------------------------------------------------------------------------------------------
// 2. Sensitivities against central differences of `simulate`.
// ---------------------------------------------------------------------------------------------

/// Compares `simulate_sens` with central differences of `simulate` at `x`, `u` and checks the
/// value part. Returns the largest relative-absolute discrepancy `|J - J_fd| / (1 + |J|)`.
fn check_sens<T, M, I, const NX: usize, const NU: usize>(
    integ: &I,
    m: &M,
    p: &M::Param,
    x: [T; NX],
    u: [T; NU],
    h: T,
    fd_step: T,
) -> f64
where
    T: Real,
    M: Model<T, NX, NU>,
    I: Integrator<T, M, NX, NU>,
{
    let mut a = [[T::ZERO; NX]; NX];
    let mut b = [[T::ZERO; NU]; NX];
    let xn_sens = integ.simulate_sens(m, p, &x, &u, h, &mut a, &mut b);
    let xn = integ.simulate(m, p, &x, &u, h);
    for i in 0..NX {
        let (v, w) = (xn_sens[i].to_f64(), xn[i].to_f64());
        // The value part goes through exactly the same operations (no division in the models),
        // so the results agree bit for bit; 1e-15 relative leaves room for a contraction the
        // compiler might apply differently in the two instantiations.
        assert!(
            v == w || (v - w).abs() <= 1e-15 * w.abs(),
            "x_next[{i}]: sens {v:e} vs simulate {w:e}"
        );
    }
    let two_h = 2.0 * fd_step.to_f64();
    let mut worst = 0.0f64;
    for j in 0..NX {
        let (mut xp, mut xm) = (x, x);
        xp[j] += fd_step;
        xm[j] -= fd_step;
        let fp = integ.simulate(m, p, &xp, &u, h);
        let fm = integ.simulate(m, p, &xm, &u, h);
        for i in 0..NX {
            let fd = (fp[i].to_f64() - fm[i].to_f64()) / two_h;
            let an = a[i][j].to_f64();
            worst = worst.max((an - fd).abs() / (1.0 + an.abs()));
        }
    }
    for j in 0..NU {
        let (mut up, mut um) = (u, u);
        up[j] += fd_step;
        um[j] -= fd_step;
        let fp = integ.simulate(m, p, &x, &up, h);
        let fm = integ.simulate(m, p, &x, &um, h);
        for i in 0..NX {
            let fd = (fp[i].to_f64() - fm[i].to_f64()) / two_h;
            let an = b[i][j].to_f64();
            worst = worst.max((an - fd).abs() / (1.0 + an.abs()));
        }
    }
    worst
}

/// Runs `check_sens` for all four methods (via `AnyErk`) and steps 1 and 3 at random points.
fn sens_all<T, M, const NX: usize, const NU: usize>(
    m: &M,
    p: &M::Param,
    seed: u64,
    h: T,
    fd_step: T,
) -> f64
where
    T: Real,
    M: Model<T, NX, NU>,
{
    let mut rng = Rng(seed);
    let mut worst = 0.0f64;
    for stages in 1..=4 {
        for steps in [1usize, 3] {
            let integ = AnyErk::<T>::with_stages(stages, steps).unwrap();
            for _ in 0..5 {
                let x: [T; NX] = core::array::from_fn(|_| T::of(rng.range(-1.5, 1.5)));
                let u: [T; NU] = core::array::from_fn(|_| T::of(rng.range(-1.0, 1.0)));
                worst = worst.max(check_sens(&integ, m, p, x, u, h, fd_step));
            }
        }
    }
    worst
}

#[test]
fn sensitivities_match_central_differences_f64() {
    let pp = PendulumParam {
        g_over_l: 9.81,
        damping: 0.3,
    };
    // h = 0.1: a typical shooting interval, with |A| = O(1).
    let w1 = sens_all::<f64, _, 2, 1>(&Pendulum, &pp, 11, 0.1, 1e-6);
    let w2 = sens_all::<f64, _, 3, 2>(&Unicycle, &(), 12, 0.5, 1e-6);
    println!("f64 worst relative FD discrepancy: pendulum {w1:e}, unicycle {w2:e}");
    // Central differences with step d = 1e-6: truncation d^2 / 6 |F'''| ~ 1e-12 * O(10), rounding
    // eps |F| / d ~ 2e-16 * O(1) / 1e-6 ~ 1e-10 (times a few for the rounding of the stages).
    // 1e-7 is a factor ~100 above both; a wrong Jacobian entry would be off by O(h) >= 1e-2.
    assert!(w1 <= 1e-7, "pendulum: {w1:e}");
    assert!(w2 <= 1e-7, "unicycle: {w2:e}");
}

#[test]
fn sensitivities_match_central_differences_f32() {
    let pp = PendulumParam {
        g_over_l: 9.81f32,
        damping: 0.3,
    };
    let w1 = sens_all::<f32, _, 2, 1>(&Pendulum, &pp, 21, 0.1, 1e-2);
    let w2 = sens_all::<f32, _, 3, 2>(&Unicycle, &(), 22, 0.5, 1e-2);
    println!("f32 worst relative FD discrepancy: pendulum {w1:e}, unicycle {w2:e}");
    // Step d = 1e-2: truncation d^2 / 6 |F'''| ~ 2e-5 * O(10) = 2e-4 at worst; rounding of each
    // simulate ~ 10 eps32 |F| ~ 1e-6, divided by 2 d: 5e-5. 1e-3 is above both with margin; a wrong
    // entry would be off by O(h) >= 1e-2.
    assert!(w1 <= 1e-3, "pendulum: {w1:e}");
    assert!(w2 <= 1e-3, "unicycle: {w2:e}");
}

#[test]
fn f32_sensitivities_agree_with_f64() {
    // The same discrete map in f32 and f64: the exact Jacobians differ only by f32 rounding,
    // ~ (stages * steps) * eps32 * |A| ~ 12 * 1.2e-7 * O(3) ~ 5e-6; 1e-4 leaves margin.
    let mut rng = Rng(31);
    let integ64 = Erk::<f64, 4>::rk4(3);
    let integ32 = Erk::<f32, 4>::rk4(3);
    for _ in 0..10 {
        let x: [f64; 3] = core::array::from_fn(|_| rng.range(-1.5, 1.5));
        let u: [f64; 2] = core::array::from_fn(|_| rng.range(-1.0, 1.0));
        let (x32, u32_) = (x.map(|v| v as f32), u.map(|v| v as f32));
        let (x, u) = (x32.map(f64::from), u32_.map(f64::from));
        let (mut a64, mut b64) = ([[0.0f64; 3]; 3], [[0.0f64; 2]; 3]);
        let (mut a32, mut b32) = ([[0.0f32; 3]; 3], [[0.0f32; 2]; 3]);
        let x64 = integ64.simulate_sens(&Unicycle, &(), &x, &u, 0.5, &mut a64, &mut b64);
        let x32n = integ32.simulate_sens(&Unicycle, &(), &x32, &u32_, 0.5, &mut a32, &mut b32);
        for i in 0..3 {
            assert!((x64[i] - x32n[i] as f64).abs() <= 1e-4 * (1.0 + x64[i].abs()));
            for j in 0..3 {
                let d = (a64[i][j] - a32[i][j] as f64).abs();
                assert!(d <= 1e-4 * (1.0 + a64[i][j].abs()), "A[{i}][{j}]: {d:e}");
            }
            for j in 0..2 {
                let d = (b64[i][j] - b32[i][j] as f64).abs();
                assert!(d <= 1e-4 * (1.0 + b64[i][j].abs()), "B[{i}][{j}]: {d:e}");
            }
        }
    }
}

#[test]
fn oscillator_sensitivities_equal_the_discrete_transition_matrix() {
    // For a linear model the map is x_next = Phi x + Gamma u with Phi, Gamma independent of the
    // point; RK4 on x' = [[0,1],[-1,0]] x + [0,1] u with one step h gives
    // Phi = I + hJ + h^2 J^2 / 2 + h^3 J^3 / 6 + h^4 J^4 / 24, J^2 = -I, J^4 = I.
    let h = 0.3f64;
    let integ = Erk::<f64, 4>::rk4(1);
    let (mut a, mut b) = ([[0.0; 2]; 2], [[0.0; 1]; 2]);
    integ.simulate_sens(&Oscillator, &(), &[0.2, -0.1], &[0.5], h, &mut a, &mut b);
    let c = 1.0 - h * h / 2.0 + h.powi(4) / 24.0;
    let s = h - h.powi(3) / 6.0;
    let phi = [[c, s], [-s, c]];
    for i in 0..2 {
        for j in 0..2 {
            // A handful of roundings of O(1) numbers.
            assert_close(a[i][j], phi[i][j], 1e-15, &format!("A[{i}][{j}]"));
        }
    }
    // With the shift y = x - (u, 0), y' = J y and RK4 commutes with affine changes of variables:
    // x_next = (u, 0) + Phi (x - (u, 0)), so B = (I - Phi) (1, 0)' = (1 - c, s)'.
    assert_close(b[0][0], 1.0 - c, 1e-15, "B[0]");
    assert_close(b[1][0], s, 1e-15, "B[1]");
}

// ---------------------------------------------------------------------------------------------
// 3. Tableau validation.
// ---------------------------------------------------------------------------------------------

#[test]
fn builtin_tableaus_are_valid() {
    assert!(ButcherTableau::<f64, 1>::euler().is_valid());
    assert!(ButcherTableau::<f64, 2>::midpoint().is_valid());
    assert!(ButcherTableau::<f64, 3>::rk3().is_valid());
    assert!(ButcherTableau::<f64, 4>::rk4().is_valid());
    assert!(ButcherTableau::<f32, 1>::euler().is_valid());
    assert!(ButcherTableau::<f32, 2>::midpoint().is_valid());
    assert!(ButcherTableau::<f32, 3>::rk3().is_valid());
    assert!(ButcherTableau::<f32, 4>::rk4().is_valid());
}

#[test]
fn invalid_tableaus_are_rejected() {
    // A non-zero diagonal entry (implicit method), with c adjusted so only that is wrong.
    let mut t = ButcherTableau::<f64, 2>::midpoint();
    t.a[1][1] = 0.25;
    t.c[1] = 0.75;
    assert!(!t.is_valid());
    let mut t = ButcherTableau::<f64, 1>::euler();
    t.a[0][0] = 1.0;
    t.c[0] = 1.0;
    assert!(!t.is_valid());
    // A non-zero entry above the diagonal.
    let mut t = ButcherTableau::<f64, 3>::rk3();
    t.a[0][2] = 0.1;
    t.c[0] = 0.1;
    assert!(!t.is_valid());
    // Weights not summing to 1.
    let mut t = ButcherTableau::<f64, 4>::rk4();
    t.b[3] = 0.2;
    assert!(!t.is_valid());
    let mut t = ButcherTableau::<f32, 2>::midpoint();
    t.b = [0.5, 0.6];
    assert!(!t.is_valid());
    // Nodes inconsistent with the rows of a.
    let mut t = ButcherTableau::<f64, 3>::rk3();
    t.c[2] = 0.9;
    assert!(!t.is_valid());
}

// ---------------------------------------------------------------------------------------------
// 4. Run-time dispatch.
// ---------------------------------------------------------------------------------------------

fn assert_same<I1, I2>(a: &I1, b: &I2, what: &str)
where
    I1: Integrator<f64, Unicycle, 3, 2>,
    I2: Integrator<f64, Unicycle, 3, 2>,
{
    let x = [0.3, -0.8, 1.1];
    let u = [0.4, -0.2];
    let h = 0.4;
    assert_eq!(
        a.simulate(&Unicycle, &(), &x, &u, h),
        b.simulate(&Unicycle, &(), &x, &u, h),
        "{what}: simulate"
    );
    let (mut a1, mut b1) = ([[0.0; 3]; 3], [[0.0; 2]; 3]);
    let (mut a2, mut b2) = ([[0.0; 3]; 3], [[0.0; 2]; 3]);
    let x1 = a.simulate_sens(&Unicycle, &(), &x, &u, h, &mut a1, &mut b1);
    let x2 = b.simulate_sens(&Unicycle, &(), &x, &u, h, &mut a2, &mut b2);
    // The same code path: bit-identical.
    assert_eq!(x1, x2, "{what}: x_next");
    assert_eq!(a1, a2, "{what}: A");
    assert_eq!(b1, b2, "{what}: B");
}

#[test]
fn any_erk_dispatches_to_the_same_method() {
    for steps in [1usize, 2, 5] {
        let e1 = AnyErk::with_stages(1, steps).unwrap();
        let e2 = AnyErk::with_stages(2, steps).unwrap();
        let e3 = AnyErk::with_stages(3, steps).unwrap();
        let e4 = AnyErk::with_stages(4, steps).unwrap();
        for (e, s) in [(&e1, 1usize), (&e2, 2), (&e3, 3), (&e4, 4)] {
            assert_eq!(e.stages(), s);
            assert_eq!(e.steps(), steps);
        }
        let ctx = format!("steps={steps}");
        let euler = Erk {
            tableau: ButcherTableau::euler(),
            steps,
        };
        let mid = Erk {
            tableau: ButcherTableau::midpoint(),
            steps,
        };
        let rk3 = Erk {
            tableau: ButcherTableau::rk3(),
            steps,
        };
        assert_same(&e1, &euler, &format!("euler {ctx}"));
        assert_same(&e2, &mid, &format!("midpoint {ctx}"));
        assert_same(&e3, &rk3, &format!("rk3 {ctx}"));
        assert_same(&e4, &Erk::rk4(steps), &format!("rk4 {ctx}"));
        // And different methods really differ (so the comparisons above can fail).
        let x = [0.3, -0.8, 1.1];
        let u = [0.4, -0.2];
        let r1 = Integrator::<f64, Unicycle, 3, 2>::simulate(&e1, &Unicycle, &(), &x, &u, 0.4);
        let r4 = Integrator::<f64, Unicycle, 3, 2>::simulate(&e4, &Unicycle, &(), &x, &u, 0.4);
        assert_ne!(r1, r4);
    }
}

#[test]
fn any_erk_rejects_unsupported_configurations() {
    assert!(AnyErk::<f64>::with_stages(5, 1).is_none());
    assert!(AnyErk::<f64>::with_stages(0, 1).is_none());
    assert!(AnyErk::<f64>::with_stages(4, 0).is_none());
    assert!(AnyErk::<f32>::with_stages(1, 0).is_none());
    assert!(AnyErk::<f32>::with_stages(4, 1).is_some());
}
