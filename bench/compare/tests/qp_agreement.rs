//! Clarabel and our interior point on the reference problem's condensed QPs.

use nanompc_compare::problem::Reference;
use nanompc_compare::qp::{
    ClarabelData, OurQp, OwnedQp, clarabel_setup, clarabel_solve, max_abs_diff, polish,
};
use nanompc_ocp::QpMethod;
use nanompc_quad::NX;
use nanompc_sim::{Command, Plant, RatePlant, Scenario};

/// The condensed QPs of the RTI closed loop of `scenario` at the control steps `at`.
fn qps(n: usize, scenario: &Scenario, at: &[usize]) -> Vec<(usize, OwnedQp)> {
    let p = Reference::new(n);
    let mut s = p.solver(QpMethod::Condensed);
    let mut plant = RatePlant::new(&p.config.vehicle, scenario.initial, 10);
    s.initialize(&scenario.initial.rate_state(), &p.u_ref());
    let mut xref = vec![[0.0; NX]; n + 1];
    let mut out = Vec::new();
    let last = *at.iter().max().unwrap();
    for k in 0..=last {
        let t = k as f64 * p.dt();
        let x0 = plant.state().rate_state();
        p.state_refs(t, scenario.reference.as_ref(), &mut xref);
        p.set_references(&mut s, &xref);
        s.prepare().unwrap();
        if at.contains(&k) {
            out.push((k, OwnedQp::of(&s.condensed_qp(&x0).unwrap())));
        }
        s.feedback(&x0).unwrap();
        let u = s.command();
        plant.advance(
            &Command {
                thrust_n: u[0],
                rates_rad_s: [u[1], u[2], u[3]],
            },
            p.dt(),
        );
    }
    out
}

#[test]
fn clarabel_agrees_with_our_interior_point() {
    let mut all = qps(10, &Scenario::helix(), &[0, 1, 30, 120]);
    // The hover climb from the ground: the first steps saturate the thrust (the IPM runs at
    // step 0 for N = 10, steps 0 to 2 for N = 20).
    let hover = qps(10, &Scenario::hover(), &[0, 1, 2, 5]);
    all.extend(hover.into_iter().map(|(k, q)| (100 + k, q)));
    let hover = qps(20, &Scenario::hover(), &[0, 1, 2]);
    all.extend(hover.into_iter().map(|(k, q)| (200 + k, q)));
    // A helix QP with its box shrunk around the origin, so that many bounds are active.
    let (_, mut tight) = all[0].clone();
    let mut ours = OurQp::new(tight.n);
    ours.as_run(&tight);
    let z = ours.z().to_vec();
    for i in 0..tight.n {
        let half = 0.5 * z[i].abs();
        tight.lb[i] = tight.lb[i].max(-half - 1e-3);
        tight.ub[i] = tight.ub[i].min(half + 1e-3);
    }
    all.push((300, tight));
    let mut with_active = 0;
    for (tag, qp) in &all {
        let data = ClarabelData::of(qp);
        let mut c = clarabel_setup(&data);
        let cr = clarabel_solve(&mut c);
        assert!(cr.solved, "QP {tag}: Clarabel did not solve");
        let mut ours = OurQp::new(qp.n);
        let oi = ours.ipm_cold(qp);
        assert!(oi.solved, "QP {tag}: our IPM did not solve");
        let z_ipm = ours.z().to_vec();
        ours.as_run(qp);
        let z_run = ours.z().to_vec();
        // The exact solution on the active set (Cholesky), as an independent reference.
        let exact = polish(qp, &z_ipm).expect("active set confirmed");
        let active = qp.active_bounds(&exact, 1e-9);
        with_active += (active > 0) as usize;
        let d = max_abs_diff(&cr.z, &z_ipm);
        eprintln!(
            "QP {tag}: {active} active bounds, Clarabel {} it, IPM {} it; |z_C - z_IPM| {d:.1e}, |z_C - z*| {:.1e}, |z_IPM - z*| {:.1e}, |z_run - z*| {:.1e}",
            cr.iterations,
            oi.iterations,
            max_abs_diff(&cr.z, &exact),
            max_abs_diff(&z_ipm, &exact),
            max_abs_diff(&z_run, &exact)
        );
        // Both interior points stop at a relative KKT residual of 1e-8; on these QPs (N = 10,
        // condition number ~7e5) that leaves primal errors of a few 1e-7 at most.
        assert!(d < 1e-6, "QP {tag}: |z_Clarabel - z_IPM| = {d:e}");
        assert!(
            max_abs_diff(&cr.z, &exact) < 1e-6,
            "QP {tag}: Clarabel vs exact"
        );
        assert!(
            max_abs_diff(&z_ipm, &exact) < 1e-6,
            "QP {tag}: IPM vs exact"
        );
        assert!(
            max_abs_diff(&z_run, &exact) < 1e-6,
            "QP {tag}: as run vs exact"
        );
        // Same problem: the same optimal value (Clarabel's P is our packed H as it is).
        let (fc, fo) = (qp.objective(&cr.z), qp.objective(&exact));
        assert!(
            (fc - fo).abs() <= 1e-9 * (1.0 + fo.abs()),
            "QP {tag}: objective {fc} vs {fo}"
        );
        assert!(
            (c.solution.obj_val - fo).abs() <= 1e-7 * (1.0 + fo.abs()),
            "QP {tag}: Clarabel's reported objective {} vs {fo}",
            c.solution.obj_val
        );
    }
    assert!(
        with_active >= 1,
        "no QP with active bounds among the test QPs"
    );
}
