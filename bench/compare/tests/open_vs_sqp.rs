//! OpEn's PANOC and our full SQP on the first OCP of the helix: the same first input.

use nanompc_compare::bench::{SQP_TOL, helix_start_qp, input_diff, open_tolerance_of};
use nanompc_compare::open::{OpenPanoc, Scaling};
use nanompc_compare::problem::Reference;
use nanompc_compare::shooting::SingleShooting;
use nanompc_ocp::{QpMethod, Status};
use nanompc_quad::NX;
use nanompc_sim::Scenario;

#[test]
fn open_and_sqp_agree_on_the_first_input_at_the_helix_start() {
    let n = 10;
    let p = Reference::new(n);
    let scenario = Scenario::helix();
    let x0 = scenario.initial.rate_state();
    let mut xref = vec![[0.0; NX]; n + 1];
    p.state_refs(0.0, scenario.reference.as_ref(), &mut xref);
    let (lb, ub) = p.stacked_bounds();
    let mut obj = SingleShooting::new(&p);
    obj.set(&x0, &xref);

    // Ours, as in the benchmark (tolerance 1e-4), and a tight reference solution.
    let solve = |tol: f64| {
        let mut s = p.solver_with_tol(QpMethod::Auto, tol);
        p.set_references(&mut s, &xref);
        s.initialize(&x0, &p.u_ref());
        let info = s.solve(&x0).expect("SQP solves");
        assert_eq!(info.status, Status::Converged, "{info:?}");
        let u: Vec<f64> = (0..n).flat_map(|k| s.input(k).unwrap()).collect();
        u
    };
    let u_sqp = solve(SQP_TOL);
    let u_exact = solve(1e-10);

    // OpEn as in the benchmark: Jacobi scaling, L-BFGS memory 40, our KKT test at the end.
    let qp = helix_start_qp(&p);
    let d = Scaling::Jacobi.of(&qp);
    let eps = open_tolerance_of(&qp, &d);
    let mut open =
        OpenPanoc::scaled(lb.clone(), ub.clone(), d, eps, 200_000, 40).with_kkt_target(SQP_TOL);
    open.initialize(&p.u_ref());
    let info = open.solve(&obj);
    assert!(info.converged, "{info:?}");
    let u_open = open.solution().to_vec();

    // Both meet the same test: |u - Pi(u - grad J)|_inf <= 1e-4 (gaps are zero in single
    // shooting; at our SQP's solution they are below 1e-4 too).
    let k_open = obj.kkt(&u_open, &lb, &ub);
    let k_sqp = obj.kkt(&u_sqp, &lb, &ub);
    assert!(k_open <= SQP_TOL && k_sqp <= SQP_TOL, "{k_open} {k_sqp}");
    // A KKT residual r leaves an error of up to r / lambda_min(H) in the weakest direction:
    // lambda_min = 0.01 here (the yaw rate, weighted only by dt R = 0.01), so 1e-2 rad/s for
    // the rates; the thrust is pinned by lambda ~ 1e3, so about 1e-7 N, times the coupling.
    let (dt_open, dr_open) = input_diff(&u_open[..4], &u_exact[..4]);
    let (dt_sqp, dr_sqp) = input_diff(&u_sqp[..4], &u_exact[..4]);
    let (dt, dr) = input_diff(&u_open[..4], &u_sqp[..4]);
    eprintln!(
        "OpEn {} it, {} gradients; first input vs exact: OpEn {dt_open:.1e} N {dr_open:.1e} rad/s, SQP {dt_sqp:.1e} N {dr_sqp:.1e} rad/s; OpEn vs SQP {dt:.1e} N {dr:.1e} rad/s",
        info.iterations, info.gradient_calls
    );
    assert!(dt <= 1e-4, "thrust: OpEn {} vs SQP {}", u_open[0], u_sqp[0]);
    assert!(
        dr <= 1e-2,
        "rates: OpEn {:?} vs SQP {:?}",
        &u_open[1..4],
        &u_sqp[1..4]
    );
    // The same local minimum: objective values within what the tolerance allows,
    // |J - J*| <= |grad|^2 / (2 lambda_min) ~ (1e-4)^2 40 / 0.02 = 2e-5.
    let (j_open, j_sqp, j_ex) = (obj.cost(&u_open), obj.cost(&u_sqp), obj.cost(&u_exact));
    assert!(
        (j_open - j_ex).abs() <= 2e-5 && (j_sqp - j_ex).abs() <= 2e-5,
        "J: OpEn {j_open}, SQP {j_sqp}, exact {j_ex}"
    );
}
