//! The realistic plant: equilibria, the inner loops' responses, ground contact and crashes,
//! latency, delays, disturbances and determinism.

use nanompc_quad::Vehicle;
use nanompc_sim::plant13::{CrashReason, PlantConfig, RealisticPlant};
use nanompc_sim::sensors::Window;
use nanompc_sim::{Command, Plant, State};

const V: Vehicle = Vehicle::CF21_BARE;

fn hover_cmd() -> Command {
    Command {
        thrust_n: V.hover_thrust_n(),
        rates_rad_s: [0.0; 3],
    }
}

/// The default plant without noise (so that a test sees the physics alone).
fn quiet() -> PlantConfig {
    let mut c = PlantConfig::default();
    c.sensors.noise = false;
    c
}

fn run(p: &mut RealisticPlant, cmd: &Command, seconds: f64) {
    let n = (seconds / 0.01).round() as usize;
    for _ in 0..n {
        p.advance(cmd, 0.01);
    }
}

#[test]
fn hover_is_an_equilibrium_with_lag_and_rate_loop() {
    let mut p = RealisticPlant::new(&quiet(), State::at_rest([0.0, 0.0, 1.0]), 1).unwrap();
    run(&mut p, &hover_cmd(), 2.0);
    let s = p.state();
    // Equal motors from the start. The firmware's power distribution commands whole units of
    // 0.12 / 65535 N per motor, so the hover thrust is short by less than one unit a motor: at
    // most 4 x 1.83e-6 N / 27 g = 2.7e-4 m/s^2, 5.4e-4 m over 2 s. Measured: 1.7e-5 m.
    assert!((s.pos[2] - 1.0).abs() < 1e-4, "{:?}", s.pos);
    assert!(s.rates.iter().all(|w| w.abs() < 1e-9));
    assert!(p.crash().is_none() && !p.on_ground());
}

#[test]
fn rate_loop_and_motor_lag_responses() {
    // A 1 rad/s roll-rate step through the firmware's rate loop (derivative of the filtered gyro)
    // with 25 ms motors. Measured: 1.085 rad/s at 40 ms, overshoot to 1.171 at 54 ms from the
    // integral, 1.023 at 0.3 s.
    let mut p = RealisticPlant::new(&quiet(), State::at_rest([0.0, 0.0, 1.0]), 1).unwrap();
    let cmd = Command {
        thrust_n: V.hover_thrust_n(),
        rates_rad_s: [1.0, 0.0, 0.0],
    };
    let mut w = Vec::new();
    for _ in 0..150 {
        p.advance(&cmd, 0.002);
        w.push(p.state().rates[0]);
    }
    assert!((w[19] - 1.085).abs() < 0.05, "at 40 ms: {}", w[19]);
    assert!(w.iter().all(|x| *x < 1.22), "overshoot");
    assert!((w[149] - 1.0).abs() < 0.05, "at 0.3 s: {}", w[149]);
    // Motor lag alone (rate loop off): a thrust step reaches 1 - 1/e of its size after one time
    // constant (exact discretisation: to rounding, plus the 0.5 ms grid of the step).
    let mut c = quiet();
    c.rate_loop.enabled = false;
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 1.0]), 1).unwrap();
    let h = V.hover_thrust_n();
    let up = Command {
        thrust_n: h + 0.1,
        rates_rad_s: [0.0; 3],
    };
    p.advance(&up, 0.025);
    let total: f64 = p.motor_thrusts_n().iter().sum();
    let want = h + 0.1 * (1.0 - (-1.0f64).exp());
    // Exact to the command's quantisation: one unit, 1.83e-6 N, per motor (measured 7e-7 N).
    assert!((total - want).abs() < 7.4e-6, "{total} vs {want}");
}

#[test]
fn starts_on_the_ground_and_lifts_off() {
    let mut p = RealisticPlant::new(&quiet(), State::at_rest([0.3, 0.0, 0.0]), 1).unwrap();
    assert!(p.on_ground());
    // Below the weight: stays exactly on the ground, no crash, no sinking.
    run(
        &mut p,
        &Command {
            thrust_n: 0.5 * V.hover_thrust_n(),
            rates_rad_s: [0.0; 3],
        },
        1.0,
    );
    assert_eq!(p.state().pos, [0.3, 0.0, 0.0]);
    assert!(p.crash().is_none() && p.on_ground());
    // Above: lifts off and climbs.
    run(
        &mut p,
        &Command {
            thrust_n: 1.3 * V.hover_thrust_n(),
            rates_rad_s: [0.0; 3],
        },
        0.5,
    );
    assert!(p.state().pos[2] > 0.1 && !p.on_ground());
}

#[test]
fn hard_landing_is_a_crash_and_freezes() {
    // Motors off at 2 m: it hits the ground at sqrt(2 g h) = 6.3 m/s.
    let mut p = RealisticPlant::new(&quiet(), State::at_rest([0.0, 0.0, 2.0]), 1).unwrap();
    let off = Command::default();
    run(&mut p, &off, 1.5);
    let c = p.crash().expect("crash");
    assert_eq!(c.reason, CrashReason::HardLanding);
    // Touchdown at t = sqrt(2 h / g) = 0.64 s plus the motors' 25 ms spin-down.
    assert!((c.t_s - 0.66).abs() < 0.03, "{}", c.t_s);
    assert!(c.vz_m_s < -5.0, "{}", c.vz_m_s);
    let frozen = p.state();
    assert_eq!(frozen.pos[2], 0.0);
    run(&mut p, &hover_cmd(), 1.0);
    assert_eq!(p.state(), frozen, "frozen after the crash");
}

#[test]
fn soft_landing_is_not_a_crash() {
    // Slightly below hover thrust from 0.3 m: touches down slower than 1 m/s and rests there.
    let mut p = RealisticPlant::new(&quiet(), State::at_rest([0.0, 0.0, 0.3]), 1).unwrap();
    run(
        &mut p,
        &Command {
            thrust_n: 0.9 * V.hover_thrust_n(),
            rates_rad_s: [0.0; 3],
        },
        3.0,
    );
    assert!(p.crash().is_none() && p.on_ground());
    assert_eq!(p.state().pos[2], 0.0);
    assert_eq!(p.state().vel, [0.0; 3]);
}

#[test]
fn flipping_is_a_crash() {
    let mut p = RealisticPlant::new(&quiet(), State::at_rest([0.0, 0.0, 5.0]), 1).unwrap();
    run(
        &mut p,
        &Command {
            thrust_n: V.hover_thrust_n(),
            rates_rad_s: [8.0, 0.0, 0.0],
        },
        1.0,
    );
    let c = p.crash().expect("crash");
    assert_eq!(c.reason, CrashReason::Flipped);
    assert!(c.tilt_deg > 80.0 && c.tilt_deg < 85.0, "{}", c.tilt_deg);
}

#[test]
fn measurement_latency_and_actuation_delay() {
    // Free fall from 10 m with the motors off, 10 ms latency: the estimate at t is the truth of
    // t - 10 ms, z = 10 - g (t - 0.01)^2 / 2 (RK4 is exact on a parabola: to rounding).
    let mut c = quiet();
    c.ground.enabled = false;
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 10.0]), 1).unwrap();
    let off = Command::default();
    // The motors spin down from hover over ~100 ms: wait until they are off.
    run(&mut p, &off, 0.5);
    let z_now = p.state().pos[2];
    let v_now = p.state().vel[2];
    let m = p.measured();
    let g = V.gravity_m_s2;
    let want = z_now - v_now * 0.01 - 0.5 * g * 0.01 * 0.01;
    assert!((m.pos[2] - want).abs() < 1e-6, "{} vs {want}", m.pos[2]);
    // Actuation delay: a thrust step acts 20 ms later.
    let mut c = quiet();
    c.actuation_delay_ms = 20.0;
    c.rate_loop.enabled = false;
    c.motor.lag = false;
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 1.0]), 1).unwrap();
    let up = Command {
        thrust_n: 2.0 * V.hover_thrust_n(),
        rates_rad_s: [0.0; 3],
    };
    p.advance(&up, 0.0195);
    // Only the hover command's quantisation (under one 1.83e-6 N unit a motor: at most 5e-8 m
    // in 19.5 ms) before the step arrives.
    assert!(
        (p.state().pos[2] - 1.0).abs() < 1e-7,
        "nothing before 20 ms"
    );
    p.advance(&up, 0.0205);
    assert!(p.state().pos[2] > 1.0 + 1e-6);
}

#[test]
fn sensor_dropout_gives_nan_estimates() {
    let mut c = PlantConfig::default();
    c.sensors.dropout = Some(Window {
        from_s: 0.1,
        to_s: 0.2,
    });
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 1.0]), 1).unwrap();
    run(&mut p, &hover_cmd(), 0.15);
    assert!(p.measured().pos[0].is_nan());
    assert!(p.state().pos[0].is_finite());
    run(&mut p, &hover_cmd(), 0.1);
    assert!(p.measured().pos[0].is_finite());
}

#[test]
fn mismatch_wind_drag_and_sag() {
    // 20 % heavier than nominal on the nominal hover thrust: accelerates down at g (1/1.2 - 1).
    let mut c = quiet();
    c.mismatch.mass_scale = 1.2;
    c.rate_loop.enabled = false;
    c.motor.lag = false;
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 5.0]), 1).unwrap();
    // In the air the motors start at the plant's own hover thrust; the nominal command is less.
    run(&mut p, &hover_cmd(), 0.5);
    let a = 2.0 * (p.state().pos[2] - 5.0) / 0.25;
    let want = V.gravity_m_s2 * (1.0 / 1.2 - 1.0);
    // Exact up to the first 0.5 ms step, where the motors move from the plant's hover value.
    assert!((a - want).abs() < 0.01, "{a} vs {want}");
    // Wind of 1 m/s along x with drag: initial acceleration d v_w / m along +x.
    let mut c = quiet();
    c.drag.enabled = true;
    c.wind.enabled = true;
    c.wind.mean_m_s = [1.0, 0.0, 0.0];
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 5.0]), 1).unwrap();
    p.advance(&hover_cmd(), 0.01);
    let ax = p.state().vel[0] / 0.01;
    let want = c.drag.coeff_n_s_m[0] * 1.0 / V.mass_kg;
    // Over 10 ms the drag decays by a factor 1 - d t / m = 0.997: 0.3 % tolerance, 1 % used.
    assert!((ax - want).abs() < 0.01 * want, "{ax} vs {want}");
    // Battery sag: 6 %/min over 60 s of hover command: thrust 94 %, motors show it.
    let mut c = quiet();
    c.battery.enabled = true;
    c.battery.sag_pct_per_min = 6.0;
    c.ground.enabled = false;
    let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 100.0]), 1).unwrap();
    run(&mut p, &hover_cmd(), 60.0);
    let t: f64 = p.motor_thrusts_n().iter().sum();
    assert!((t / V.hover_thrust_n() - 0.94).abs() < 1e-3, "{t}");
}

#[test]
fn seeded_noise_is_reproducible() {
    let c = PlantConfig::default();
    let go = |seed| {
        let mut p = RealisticPlant::new(&c, State::at_rest([0.0, 0.0, 1.0]), seed).unwrap();
        run(&mut p, &hover_cmd(), 0.5);
        (p.state(), p.measured())
    };
    let (a, ma) = go(3);
    let (b, mb) = go(3);
    let (_, mc) = go(4);
    assert_eq!(a, b);
    assert_eq!(ma, mb);
    assert_ne!(ma, mc);
    // The noise has the configured size: 2 mm on position (a single draw, within 5 sigma).
    assert!((ma.pos[0] - a.pos[0]).abs() < 5.0 * c.sensors.pos_std_m);
    let bad = PlantConfig {
        physics_hz: 10.0,
        ..PlantConfig::default()
    };
    assert!(RealisticPlant::new(&bad, State::at_rest([0.0; 3]), 0).is_err());
}
