//! Bad input: every non-finite value or out-of-range setting is an Err with a safe command,
//! never a panic; the solver recovers on the next good measurement. On the crate's planar
//! quadrotor, whose safe input (the hover thrust) depends on its mass parameter.

mod common;
use common::{G, Planar, PlanarParams};

use nanompc_ocp::{AnyErk, Dims, Error, LsqCost, Ocp, RtiSolver, SolverSettings, Status};

type Solver = RtiSolver<f64, Planar, AnyErk<f64>, Vec<f64>, 5, 2>;

const MASS: f64 = 0.5;
const HOVER_T: f64 = MASS * G;
const HOVER: [f64; 2] = [HOVER_T, 0.0];
const X0: [f64; 5] = [0.0, 1.0, 0.0, 0.0, 0.0];

fn ocp(n: usize) -> Ocp<f64, 5, 2> {
    let w = [100.0, 100.0, 1.0, 10.0, 10.0];
    let r = 4.0 * std::f64::consts::PI;
    Ocp {
        n,
        tf: 1.0,
        cost: LsqCost::diagonal(w, [1.0, 0.1], w),
        u_min: [0.0, -r],
        u_max: [2.0 * HOVER_T, r],
    }
}

fn build_with(
    o: Ocp<f64, 5, 2>,
    settings: SolverSettings<f64>,
    buf_len: usize,
) -> Result<Solver, Error> {
    RtiSolver::builder_with_param(Planar, PlanarParams { mass_kg: MASS }, o)
        .integrator(AnyErk::with_stages(4, 3).unwrap())
        .settings(settings)
        .build(vec![0.0; buf_len])
}

fn build(o: Ocp<f64, 5, 2>, buf_len: usize) -> Result<Solver, Error> {
    build_with(o, SolverSettings::default(), buf_len)
}

fn len() -> usize {
    Dims::new(5, 2, 10).buffer_len()
}

/// A solver that has been tracking a hover target at 1.2 m for a few steps, so that its last
/// command is not the safe one.
fn tracking() -> Solver {
    let mut s = build(ocp(10), len()).unwrap();
    let mut target = X0;
    target[1] = 1.2;
    s.initialize(&X0, &HOVER);
    for k in 0..10 {
        s.set_reference(k, &target, &HOVER).unwrap();
    }
    s.set_terminal_reference(&target);
    for _ in 0..3 {
        s.prepare().unwrap();
        s.feedback(&X0).unwrap();
    }
    assert!(s.command()[0] > HOVER_T + 1e-3, "climbing towards 1.2 m");
    s
}

fn assert_safe(s: &Solver) {
    assert_eq!(s.command(), HOVER);
}

fn recovers(s: &mut Solver) {
    s.prepare().unwrap();
    let info = s.feedback(&X0).unwrap();
    assert_eq!(info.status, Status::Converged);
    let u = s.command();
    assert!(u.iter().all(|v| v.is_finite()) && u[0] > HOVER_T, "{u:?}");
}

#[test]
fn nan_state_gives_err_and_safe_command() {
    let mut s = tracking();
    s.prepare().unwrap();
    let mut x = X0;
    x[2] = f64::NAN;
    assert_eq!(s.feedback(&x), Err(Error::NonFiniteState));
    assert_safe(&s);
    recovers(&mut s);
    assert_eq!(s.solve(&x), Err(Error::NonFiniteState));
    assert_safe(&s);
}

#[test]
fn infinite_state_gives_err_and_safe_command() {
    let mut s = tracking();
    s.prepare().unwrap();
    let mut x = X0;
    x[4] = f64::NEG_INFINITY;
    assert_eq!(s.feedback(&x), Err(Error::NonFiniteState));
    assert_safe(&s);
    recovers(&mut s);
}

#[test]
fn nan_reference_gives_err_and_safe_command() {
    let mut s = tracking();
    let mut r = X0;
    r[0] = f64::NAN;
    s.set_reference(4, &r, &HOVER).unwrap();
    s.prepare().unwrap();
    assert_eq!(s.feedback(&X0), Err(Error::NonFiniteReference));
    assert_safe(&s);
    // A good reference again: back to normal.
    s.set_reference(4, &X0, &HOVER).unwrap();
    s.prepare().unwrap();
    assert!(s.feedback(&X0).is_ok());
}

#[test]
fn infinite_reference_gives_err_and_safe_command() {
    let mut s = tracking();
    s.set_terminal_reference(&[f64::INFINITY; 5]);
    s.prepare().unwrap();
    assert_eq!(s.feedback(&X0), Err(Error::NonFiniteReference));
    assert_safe(&s);
    let mut s = tracking();
    s.set_reference(0, &X0, &[f64::INFINITY, 0.0]).unwrap();
    s.prepare().unwrap();
    assert_eq!(s.feedback(&X0), Err(Error::NonFiniteReference));
    assert_safe(&s);
}

#[test]
fn non_finite_parameters_give_err_then_recover() {
    let mut s = tracking();
    let good = *s.param();
    s.set_param(PlanarParams { mass_kg: 0.0 });
    // T / 0 is infinite: integration fails, the iterate is reset, the command is safe.
    assert_eq!(s.prepare(), Err(Error::NonFiniteResult));
    assert_eq!(
        s.command(),
        [0.0, 0.0],
        "safe input of the m = 0 model: m g = 0"
    );
    assert_eq!(s.feedback(&X0), Err(Error::NotPrepared));
    s.set_param(good);
    recovers(&mut s);
}

#[test]
fn dimension_and_settings_errors_are_errs() {
    let len = len();
    assert_eq!(build(ocp(10), len - 1).err(), Some(Error::BufferTooSmall));
    assert!(build(ocp(10), len + 5).is_ok(), "a longer buffer is fine");
    let invalid =
        |o: Ocp<f64, 5, 2>| matches!(build(o, len).err(), Some(Error::InvalidSettings(_)));
    let mut o = ocp(10);
    o.n = 0;
    assert!(invalid(o), "n = 0");
    let mut o = ocp(10);
    o.tf = 0.0;
    assert!(invalid(o), "tf = 0");
    let mut o = ocp(10);
    o.u_min[0] = o.u_max[0];
    assert!(invalid(o), "an empty input box");
    let mut o = ocp(10);
    o.cost.r[1][1] = 0.0;
    assert!(invalid(o), "R singular");
    let mut o = ocp(10);
    o.cost.q[0][1] = 1.0;
    assert!(invalid(o), "Q not symmetric");
    let mut s = build(ocp(10), len).unwrap();
    assert_eq!(
        s.set_reference(10, &X0, &[0.0; 2]),
        Err(Error::StageOutOfRange)
    );
    assert_eq!(s.state(11), None);
    assert_eq!(s.input(10), None);
    // feedback before any prepare.
    assert_eq!(s.feedback(&X0), Err(Error::NotPrepared));
    assert_safe(&s);
    let bad = SolverSettings {
        sqp_max_iter: 0,
        ..SolverSettings::default()
    };
    assert!(matches!(
        build_with(ocp(10), bad, len).err(),
        Some(Error::InvalidSettings(_))
    ));
}
