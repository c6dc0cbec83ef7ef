//! The obstacle scenarios flown closed loop on the realistic plant: the NMPC with soft keep-out
//! constraints deviates from a reference that runs through the obstacle, never touches it, and
//! rejoins; without the constraints the same flight collides.

use nanompc_ocp::qp::ActiveSetError;
use nanompc_sim::campaign::{ControllerKind, ControllerSet, run_one_with, scenario};
use nanompc_sim::obstacle_plant::ObstacleSource;
use nanompc_sim::plant13::PlantConfig;

fn fly(name: &str, source: ObstacleSource, constrained: bool) -> nanompc_sim::campaign::RunOutcome {
    let pc = PlantConfig::default();
    let mut set = ControllerSet::realistic(pc.nominal_vehicle().unwrap());
    set.obstacles = source;
    if !constrained {
        set.obstacle_constraints = None;
    }
    let sc = scenario(name).unwrap();
    run_one_with(ControllerKind::Nmpc, &set, &sc, &pc, 1).unwrap()
}

#[test]
fn obstacle_scenarios_are_flown_without_contact() {
    // (scenario, smallest clearance of the body the flight must keep, m). The keep-out margin
    // is 0.15 m from the centre, 0.10 m from the 0.05 m body: the softened rows and the
    // tracker's estimates may eat some of it, never all.
    for (name, min_clear) in [("pillar", 0.05), ("crossing", 0.05), ("corridor", 0.05)] {
        let o = fly(name, ObstacleSource::ranger(), true);
        let m = &o.summary.metrics;
        let d = o.min_obstacle_dist_m.expect(name);
        assert!(o.crash.is_none(), "{name}: {:?}", o.crash);
        assert!(d > min_clear, "{name}: min clearance {d} m");
        assert_eq!(m.failures, 0, "{name}");
        assert_eq!(m.qp_not_converged, 0, "{name}");
        // The flight completes: every control step of the scenario (no early halt).
        let sc = scenario(name).unwrap();
        assert_eq!(
            m.steps,
            nanompc_sim::runner::step_count(sc.duration_s, o.result.period_s),
            "{name}"
        );
        assert!(m.constrained_steps > 10, "{name}: {}", m.constrained_steps);
        // It deviates from the reference (which runs through the obstacle or out of the
        // corridor) and rejoins it: at rest at the goal within 5 cm.
        assert!(m.max_pos_err_m > 0.1, "{name}: {}", m.max_pos_err_m);
        assert!(m.final_pos_err_m < 0.05, "{name}: {}", m.final_pos_err_m);
    }
}

#[test]
fn without_keep_out_rows_the_reference_collides() {
    for name in ["pillar", "crossing"] {
        let o = fly(name, ObstacleSource::Truth, false);
        let d = o.min_obstacle_dist_m.expect(name);
        assert!(d < 0.0, "{name}: {d}");
        assert_eq!(
            o.crash.map(|c| c.reason.as_str()),
            Some("collision"),
            "{name}"
        );
    }
}

#[test]
fn true_obstacles_give_at_least_the_margin() {
    // With the true obstacles the only loss of clearance is the soft constraints' give.
    let o = fly("pillar", ObstacleSource::Truth, true);
    let d = o.min_obstacle_dist_m.unwrap();
    assert!(d > 0.08 && d < 0.2, "{d}");
}

#[test]
fn a_qp_the_active_set_refuses_is_logged_with_its_reason() {
    // Keep-out rows without a quadratic slack weight: the dual active set refuses every QP
    // with a row in it (not strictly convex in the slacks) and the interior point solves it.
    // Each such step says so (StepStats, the log's qp_fallback column) and the summary
    // counts them by reason.
    let pc = PlantConfig::default();
    let mut set = ControllerSet::realistic(pc.nominal_vehicle().unwrap());
    set.obstacles = ObstacleSource::Truth;
    let mut rows = set.obstacle_constraints.expect("the keep-out rows");
    rows.l2 = 0.0;
    set.obstacle_constraints = Some(rows);
    let sc = scenario("pillar").unwrap();
    let o = run_one_with(ControllerKind::Nmpc, &set, &sc, &pc, 1).unwrap();
    let m = &o.summary.metrics;
    let refused = o
        .result
        .rows
        .iter()
        .filter(|r| r.stats.qp_fallback == Some(ActiveSetError::NotStrictlyConvex))
        .count();
    assert!(refused > 10, "{refused} steps fell back");
    assert!(
        o.result.rows.iter().all(|r| r.stats.qp_fallback.is_none()
            || r.stats.qp_fallback == Some(ActiveSetError::NotStrictlyConvex)),
        "one reason only"
    );
    assert_eq!(
        m.qp_fallback_counts.get("not_strictly_convex"),
        Some(&refused)
    );
    assert_eq!(m.qp_fallback_counts.len(), 1);
    assert_eq!(m.status_counts.values().sum::<usize>(), m.steps);
    assert!(o.crash.is_none(), "{:?}", o.crash);
    let mut log = Vec::new();
    nanompc_sim::log::write_csv(&o.result, &mut log).unwrap();
    let logged = String::from_utf8(log)
        .unwrap()
        .lines()
        .filter(|l| l.ends_with(",not_strictly_convex"))
        .count();
    assert_eq!(logged, refused, "log rows with the reason");
}
