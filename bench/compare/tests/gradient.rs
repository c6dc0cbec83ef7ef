//! The single-shooting objective's adjoint gradient against central differences.

use nanompc_compare::problem::Reference;
use nanompc_compare::shooting::SingleShooting;
use nanompc_quad::NX;
use nanompc_sim::Scenario;

/// The helix-start objective and a varied, feasible input sequence.
fn setup(n: usize) -> (SingleShooting, Vec<f64>) {
    let p = Reference::new(n);
    let scenario = Scenario::helix();
    let mut xref = vec![[0.0; NX]; n + 1];
    p.state_refs(0.0, scenario.reference.as_ref(), &mut xref);
    let mut obj = SingleShooting::new(&p);
    // A measured state off the reference: tilted, moving.
    let mut x0 = scenario.initial.rate_state();
    let q = nanompc_quad::attitude::normalize([0.98, 0.1, -0.15, 0.05]);
    x0[3..7].copy_from_slice(&q);
    x0[7..].copy_from_slice(&[0.3, -0.2, 0.1]);
    obj.set(&x0, &xref);
    let mut seed = 11u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let u: Vec<f64> = (0..n * 4)
        .map(|i| {
            if i % 4 == 0 {
                0.265 + 0.1 * rnd()
            } else {
                2.0 * rnd()
            }
        })
        .collect();
    (obj, u)
}

fn check(n: usize) {
    let (obj, u) = setup(n);
    let mut g = vec![0.0; u.len()];
    let j = obj.gradient(&u, &mut g);
    assert!(
        (j - obj.cost(&u)).abs() <= 1e-12 * j.abs(),
        "gradient() returns the cost"
    );
    let g_max = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut err_max = 0.0f64;
    for i in 0..u.len() {
        // Central differences: truncation h^2 |J'''| / 6 and rounding eps |J| / h; with
        // h = 1e-5 both stay near 1e-10 of the largest gradient entry (observed: 1.3e-10 at
        // N = 10, 2.8e-10 at N = 20). The bound leaves a factor of about 30.
        let h = 1e-5;
        let (mut up, mut um) = (u.clone(), u.clone());
        up[i] += h;
        um[i] -= h;
        let fd = (obj.cost(&up) - obj.cost(&um)) / (2.0 * h);
        let err = (fd - g[i]).abs();
        err_max = err_max.max(err);
        assert!(
            err <= 1e-8 * (1.0 + g_max),
            "N = {n}, dJ/du[{i}]: adjoint {}, central difference {fd}, |g|_inf {g_max}",
            g[i]
        );
    }
    eprintln!("N = {n}: |g|_inf {g_max:.3e}, max |adjoint - central difference| {err_max:.2e}");
}

#[test]
fn adjoint_gradient_matches_central_differences_n10() {
    check(10);
}

#[test]
fn adjoint_gradient_matches_central_differences_n20() {
    check(20);
}

#[test]
fn kkt_measure_equals_the_sqp_residual_at_its_solution() {
    // At our full SQP's solution the single-shooting projected gradient is the reduced gradient
    // of the multiple-shooting problem up to the (tiny) gaps: the two KKT measures agree.
    let p = Reference::new(10);
    let scenario = Scenario::helix();
    let x0 = scenario.initial.rate_state();
    let mut xref = vec![[0.0; NX]; 11];
    p.state_refs(0.0, scenario.reference.as_ref(), &mut xref);
    let mut s = p.solver(nanompc_ocp::QpMethod::Auto);
    p.set_references(&mut s, &xref);
    s.initialize(&x0, &p.u_ref());
    let info = s.solve(&x0).unwrap();
    let u: Vec<f64> = (0..10).flat_map(|k| s.input(k).unwrap()).collect();
    let mut obj = SingleShooting::new(&p);
    obj.set(&x0, &xref);
    let (lb, ub) = p.stacked_bounds();
    let kkt = obj.kkt(&u, &lb, &ub);
    assert!(kkt <= 1e-4, "single-shooting KKT {kkt}");
    assert!(
        (kkt - info.kkt).abs() <= 1e-3 * info.kkt.max(1e-8) + 1e-9,
        "single shooting {kkt} vs SQP {}",
        info.kkt
    );
}
