//! The benchmark loop end to end on a few steps: every check it reports holds.

use nanompc_compare::bench::{BenchConfig, run_horizon};

#[test]
fn a_short_run_reports_consistent_checks() {
    let mut cfg = BenchConfig::new(10);
    cfg.reps = 1;
    cfg.warmup_steps = 0;
    cfg.steps = Some(4);
    let r = run_horizon(&cfg);
    let a = &r.agreement;
    assert_eq!((r.steps, a.qps), (4, 4));
    assert_eq!(a.sqp_not_converged, 0);
    assert_eq!(a.exact_not_converged, 0);
    assert!(a.sqp_kkt_max <= 1e-4);
    assert_eq!(a.clarabel_not_solved, 0);
    assert_eq!(a.exact_qp_unavailable, 0);
    // This crate's copy of the QP step is the step the solver's feedback took.
    assert!(a.as_run_vs_feedback_step_max_abs_diff < 1e-12, "{a:?}");
    assert!(a.clarabel_vs_ipm_max_abs_diff < 1e-6, "{a:?}");
    // OpEn's converged solves meet our test.
    if a.open_not_converged < 4 {
        assert!(a.open_kkt_max <= 1e-4, "{a:?}");
    }
    for t in [
        r.solvers.nanompc_sqp,
        r.solvers.open_panoc,
        r.solvers.clarabel_setup_solve,
        r.solvers.nanompc_qp_as_run,
    ] {
        assert!(t.median_us > 0.0 && t.median_us <= t.max_us);
    }
    assert!(serde_json::to_string(&r).is_ok());
}
