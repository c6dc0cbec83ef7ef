//! The two QP paths (condensed + dense Cholesky, and the Riccati recursion) fly the quadrotor's
//! reference problem identically: the same tracking and statuses in the simulator's closed loop.
//! (Their KKT operations and closed loops on the engine's own test model: crates/ocp/tests.)

mod common;
use common::assert_close;

use nanompc_ocp::QpMethod;
use nanompc_sim::metrics::Metrics;
use nanompc_sim::nmpc::{NmpcConfig, NmpcController};
use nanompc_sim::{RatePlant, RunConfig, Scenario, run};

fn fly(method: QpMethod, n: usize, scenario: Scenario) -> (Metrics, Vec<&'static str>) {
    let mut cfg = NmpcConfig::reference(n);
    cfg.qp_method = method;
    let mut ctl = NmpcController::new(cfg.clone()).unwrap();
    assert_eq!(ctl.solver().qp_method(), method);
    let mut plant = RatePlant::new(&cfg.vehicle, scenario.initial, 10);
    let r = run(
        &mut ctl,
        &mut plant,
        &scenario,
        &RunConfig { duration_s: None },
    );
    (
        Metrics::of(&r),
        r.rows.iter().map(|row| row.stats.status.as_str()).collect(),
    )
}

#[test]
fn both_paths_fly_the_reference_problem_identically() {
    for (n, sc) in [
        (10, Scenario::helix()),
        (10, Scenario::hover()),
        (20, Scenario::helix()),
    ] {
        let name = sc.name.clone();
        let (mc, sc_) = fly(QpMethod::Condensed, n, sc);
        let (mr, sr) = fly(QpMethod::Riccati, n, Scenario::by_name(&name).unwrap());
        assert_eq!(sc_, sr, "{name} N={n}: statuses differ");
        // The QP tolerance is 1e-8 and both solve the same QP: the closed loops agree far below
        // the millimetre.
        let what = format!("{name} N={n}: position RMSE in m");
        assert_close(mr.rmse_pos_m, mc.rmse_pos_m, 1e-7, &what);
        let what = format!("{name} N={n}: largest position error in m");
        assert_close(mr.max_pos_err_m, mc.max_pos_err_m, 1e-7, &what);
        assert_eq!(mc.failures + mr.failures, 0);
        assert_eq!(
            mc.qp_iters_max, mr.qp_iters_max,
            "{name} N={n}: IPM iteration counts differ"
        );
    }
}
