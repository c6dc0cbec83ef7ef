//! Every scenario closes the loop without a solver failure and within stated error bounds after
//! settling, in the paper's settings and in the CLI's default ones; the flatness reference and
//! the shifted warm start do what docs/experiments.md says they do.
//!
//! The bounds are the values measured on the reference plant (deterministic: the same numbers on
//! every machine up to floating-point reassociation), with a margin of about 2x, so that a real
//! regression (a wrong reference, a lost quaternion sign, a broken warm start) fails while
//! harmless rounding changes do not. The measured values are quoted next to each bound.

use nanompc_ocp::{QpMethod, WarmStart};
use nanompc_quad::Vehicle;
use nanompc_quad::attitude::euler_zyx;
use nanompc_sim::metrics::Metrics;
use nanompc_sim::nmpc::{NmpcConfig, NmpcController, ReferenceMode};
use nanompc_sim::{RatePlant, RunConfig, RunResult, Scenario, run};
use nanompc_traj::{Waypoint, min_snap};

/// The paper preset of the CLI: 42 g, N = 10 over 1 s at 10 Hz, ERK 4 x 3, plain reference,
/// unshifted warm start, full condensing.
fn paper() -> NmpcConfig {
    let mut c = NmpcConfig::reference(10);
    c.vehicle = Vehicle::PAPER_42G;
    c.qp_method = QpMethod::Condensed;
    c
}

/// The CLI's default preset: the reference problem with the flatness reference and the shifted
/// warm start.
fn default() -> NmpcConfig {
    let mut c = NmpcConfig::reference(10);
    c.reference = ReferenceMode::Flat;
    c.warm_start = WarmStart::Shift;
    c
}

fn fly(c: &NmpcConfig, s: &Scenario) -> RunResult {
    let mut ctl = NmpcController::new(c.clone()).expect("valid configuration");
    let mut plant = RatePlant::new(&c.vehicle, s.initial, 10);
    run(&mut ctl, &mut plant, s, &RunConfig { duration_s: None })
}

/// Largest position error from the settled window on.
fn max_settled(r: &RunResult) -> f64 {
    r.rows
        .iter()
        .filter(|x| x.t >= r.settled_from_s - 1e-9)
        .map(|x| x.pos_err_m())
        .fold(0.0, f64::max)
}

/// Closes the loop on `name` with `c` and checks: every step solved, the inputs inside the
/// vehicle's bounds, the settled RMSE and the largest settled error below the bounds.
fn check(c: &NmpcConfig, name: &str, settled_rmse: f64, settled_max: f64) -> Metrics {
    let s = Scenario::by_name(name).expect(name);
    let r = fly(c, &s);
    let m = Metrics::of(&r);
    let v = &c.vehicle;
    assert_eq!(m.steps, 200, "{name}");
    assert_eq!((m.failures, m.qp_not_converged), (0, 0), "{name}: {m:?}");
    for row in &r.rows {
        let u = &row.cmd;
        assert!(
            u.thrust_n >= v.thrust_min_n - 1e-9 && u.thrust_n <= v.thrust_max_n + 1e-9,
            "{name} t={}: thrust {}",
            row.t,
            u.thrust_n
        );
        assert!(
            u.rates_rad_s
                .iter()
                .all(|w| w.abs() <= v.rate_max_rad_s + 1e-9),
            "{name} t={}: rates {:?}",
            row.t,
            u.rates_rad_s
        );
    }
    let ms = max_settled(&r);
    assert!(
        m.rmse_pos_settled_m < settled_rmse,
        "{name}: settled RMSE {} (bound {settled_rmse})",
        m.rmse_pos_settled_m
    );
    assert!(
        ms < settled_max,
        "{name}: settled max {ms} (bound {settled_max})"
    );
    m
}

#[test]
fn paper_experiments_in_the_paper_settings() {
    let c = paper();
    // hover: the 1 m climb saturates the thrust (0.6 N for 0.41 N of weight); measured settled
    // RMSE 2.7e-8 m, settled max 2.3e-7 m, whole-run RMSE 0.1469 m (the climb itself).
    let m = check(&c, "hover", 1e-6, 1e-5);
    assert!((0.14..0.155).contains(&m.rmse_pos_m), "{}", m.rmse_pos_m);
    // steps: the window t >= 5 s still holds the 1.5 -> 2.0 m rise and the 2 s descent, flown
    // against the thrust limit; measured 1.58e-3 m RMSE, 6.8e-3 m max (1.02e-2 m overall).
    let m = check(&c, "steps", 3e-3, 1.2e-2);
    assert!(m.max_pos_err_m < 2e-2, "{}", m.max_pos_err_m);
    // takeoff-cruise-land: measured 9.7e-5 m RMSE, 2.6e-4 m max; landed at B at the end.
    let m = check(&c, "takeoff-cruise-land", 2e-4, 5e-4);
    assert!(m.final_pos_err_m < 1e-4, "{}", m.final_pos_err_m);
    // helix: measured 2.29e-4 m (acados' figure on the 27 g problem is 2.3e-4 m).
    check(&c, "helix", 4e-4, 4e-4);
}

#[test]
fn every_scenario_in_the_default_settings() {
    let c = default();
    // Measured settled RMSE / max (m): hover 1.8e-8 / 1.5e-7, steps 5.8e-4 / 2.6e-3,
    // takeoff-cruise-land 3.0e-5 / 8.5e-5, helix and circle 5.3e-6 / 5.4e-6, figure8
    // 1.6e-5 / 2.3e-5, helix-fast 1.4e-4 / 1.5e-4, figure8-fast 1.6e-3 / 3.1e-3.
    for (name, rmse, max) in [
        ("hover", 1e-6, 1e-5),
        ("steps", 1.2e-3, 5e-3),
        ("takeoff-cruise-land", 6e-5, 2e-4),
        ("helix", 1.5e-5, 1.5e-5),
        ("circle", 1.5e-5, 1.5e-5),
        ("figure8", 4e-5, 5e-5),
        ("helix-fast", 3e-4, 3e-4),
        ("figure8-fast", 3.2e-3, 6e-3),
    ] {
        check(&c, name, rmse, max);
    }
}

fn settled(c: &NmpcConfig, name: &str) -> f64 {
    let r = fly(c, &Scenario::by_name(name).expect(name));
    let m = Metrics::of(&r);
    assert_eq!(m.failures, 0, "{name}");
    m.rmse_pos_settled_m
}

#[test]
fn flatness_reference_beats_the_plain_one_on_the_fast_shapes() {
    // Shifted warm start (the default). Measured settled RMSE, plain -> flat: helix-fast
    // 4.00e-3 -> 1.43e-4 m (28x), figure8-fast 6.45e-3 -> 1.61e-3 m (4x).
    let mut c = default();
    for (name, factor) in [("helix-fast", 10.0), ("figure8-fast", 2.0)] {
        c.reference = ReferenceMode::Plain;
        let plain = settled(&c, name);
        c.reference = ReferenceMode::Flat;
        let flat = settled(&c, name);
        assert!(
            flat * factor < plain,
            "{name}: flat {flat} vs plain {plain} (expected {factor}x better)"
        );
    }
}

#[test]
fn shifted_warm_start_removes_the_rti_lag_on_the_fast_helix() {
    // With the previous solution kept unshifted (acados' default), the single Gauss-Newton step
    // linearises one stage behind the moving reference; on the fast helix (0.3 rad of phase per
    // step) that costs about 2 cm, whatever the reference. Measured plain reference: keep
    // 1.87e-2 m, shift 4.00e-3 m; flat reference: keep 1.85e-2 m, shift 1.43e-4 m.
    for mode in [ReferenceMode::Plain, ReferenceMode::Flat] {
        let mut c = default();
        c.reference = mode;
        c.warm_start = WarmStart::Keep;
        let keep = settled(&c, "helix-fast");
        c.warm_start = WarmStart::Shift;
        let shift = settled(&c, "helix-fast");
        assert!(shift * 3.0 < keep, "{mode:?}: shift {shift} vs keep {keep}");
    }
}

#[test]
fn flat_reference_keeps_the_quaternion_sign_through_a_full_turn_of_yaw() {
    // Yaw winds from 0 to 7 rad (past pi and 2 pi) while the vehicle moves: the flatness
    // reference must stay in the hemisphere of the flown attitude at every stage and step, or
    // the cost would pull the vehicle the long way round. Measured: max error 1.8e-5 m, final
    // yaw error 3.9e-6 rad.
    let w = |t_s, x, y, yaw| Waypoint {
        t_s,
        pos: [x, y, 1.0],
        yaw,
    };
    let traj = min_snap(&[
        w(0.0, 0.0, 0.0, 0.0),
        w(3.0, 1.0, 0.5, 2.0),
        w(6.0, 0.0, 1.0, 4.5),
        w(9.0, -1.0, 0.0, 7.0),
        w(12.0, 0.0, 0.0, 7.0),
    ])
    .expect("valid waypoints");
    let s = Scenario::new("yaw-winding", Box::new(traj), 15.0);
    let r = fly(&default(), &s);
    let m = Metrics::of(&r);
    assert_eq!(m.failures, 0);
    assert!(m.max_pos_err_m < 5e-5, "max error {}", m.max_pos_err_m);
    let q = r.rows.last().expect("rows").state.quat;
    let yaw_err = libm::remainder(euler_zyx(q)[2] - 7.0, 2.0 * core::f64::consts::PI);
    assert!(yaw_err.abs() < 1e-5, "final yaw error {yaw_err} rad");
    // The flown quaternion went round continuously: after 7 rad of yaw its scalar part is
    // cos(3.5) < 0 (the sign a continuous path arrives at), not the flipped +|cos(3.5)|.
    assert!(q[0] < -0.9, "q = {q:?}");
}

#[test]
fn a_control_rate_other_than_the_horizon_grid_runs_at_that_rate() {
    // 20 Hz control with the horizon's 10 intervals of 0.1 s: 400 steps, reference helix.
    // Measured settled RMSE 2.77e-4 m with the plain reference and the unshifted warm start.
    let mut c = NmpcConfig::reference(10);
    c.control_period_s = Some(0.05);
    let r = fly(&c, &Scenario::helix());
    let m = Metrics::of(&r);
    assert_eq!((m.steps, m.failures), (400, 0));
    assert!((r.period_s - 0.05).abs() < 1e-15);
    assert!(m.rmse_pos_settled_m < 5e-4, "{}", m.rmse_pos_settled_m);
    c.control_period_s = Some(0.0);
    assert!(NmpcController::new(c).is_err());
}

#[test]
fn logged_reference_attitude_is_the_flatness_attitude() {
    // On the reference helix the logged reference attitude tilts toward the centre by
    // atan(r w^2 / g) = atan(1.0966 / 9.81) = 6.38 degrees.
    let r = fly(&default(), &Scenario::helix());
    let last = r.rows.last().expect("rows");
    let e = euler_zyx(last.quat_ref);
    let tilt = libm::acos(libm::cos(e[0]) * libm::cos(e[1]));
    let w = 2.0 * core::f64::consts::PI / 6.0;
    let want = libm::atan(w * w / 9.81);
    assert!((tilt - want).abs() < 1e-9, "tilt {tilt} vs {want}");
    // The flown attitude agrees after settling (flat reference, shifted warm start).
    let q = last.state.quat;
    let d: f64 = (0..4).map(|k| q[k] * last.quat_ref[k]).sum();
    assert!(d > 1.0 - 1e-6, "attitude mismatch {d}");
}
