//! The simulator's models of the firmware against the firmware's own code: golden traces
//! recorded from crazyflie-firmware (tests/golden/*.csv; the commit and the command that
//! regenerates them are in each file's first lines).

use nanompc_sim::power::{self, PowerConfig};
use nanompc_sim::rate_loop::{FirmwareRateLoop, LegacyCommand, Lpf2p, RateLoopConfig};
use std::collections::HashMap;

/// A trace: its column names and rows of numbers.
struct Trace {
    cols: HashMap<String, usize>,
    rows: Vec<Vec<f64>>,
}

impl Trace {
    fn read(name: &str) -> Self {
        let path = format!("{}/tests/golden/{name}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let cols = lines
            .next()
            .unwrap()
            .split(',')
            .enumerate()
            .map(|(i, c)| (c.to_string(), i))
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        Self { cols, rows }
    }

    fn get(&self, row: &[f64], col: &str) -> f64 {
        row[self.cols[col]]
    }
}

/// The gyro filter: the same `f32` biquad; the coefficients come from `tanf`/`cosf`, whose last
/// bit may differ between the C library and Rust, so outputs agree to a few `f32` ulps of the
/// ~100 deg/s signal: measured 7.5e-6 deg/s, bound 5e-5.
#[test]
fn the_gyro_low_pass_is_the_firmwares() {
    let t = Trace::read("gyro_lpf.csv");
    assert_eq!(t.rows.len(), 2000);
    let mut f = Lpf2p::new(1000.0, 80.0);
    let mut worst = 0.0f64;
    for r in &t.rows {
        let y = f.apply(t.get(r, "x") as f32) as f64;
        worst = worst.max((y - t.get(r, "y")).abs());
    }
    eprintln!("gyro low-pass: largest difference {worst:e} deg/s");
    assert!(worst <= 5e-5, "largest difference {worst:e} deg/s");
}

/// The rate loop, mixing and cap: the firmware runs the rate loop on even ticks (500 Hz of the
/// 1 kHz stabilizer) and holds its outputs in between. Our `f32` model computes the same
/// operations in the same order, so the int16 commands agree exactly, and so do the mixed and
/// capped motor commands.
#[test]
fn the_rate_loop_mixer_and_cap_are_the_firmwares() {
    let t = Trace::read("rate_loop.csv");
    assert_eq!(t.rows.len(), 3000);
    let mut l = FirmwareRateLoop::new(&RateLoopConfig::default());
    let mut out = LegacyCommand::default();
    let (mut checked, mut zero_thrust) = (0, 0);
    for r in &t.rows {
        let g = |c: &str| t.get(r, c) as f32;
        let tick = t.get(r, "tick") as u64;
        if tick.is_multiple_of(2) {
            out = l.update(
                [
                    g("sp_roll_rate_deg_s"),
                    g("sp_pitch_rate_deg_s"),
                    g("sp_yaw_rate_deg_s"),
                ],
                g("sp_thrust"),
                [g("gyro_x_deg_s"), g("gyro_y_deg_s"), g("gyro_z_deg_s")],
                [g("att_roll_deg"), g("att_pitch_deg"), g("att_yaw_deg")],
            );
            let want = (
                t.get(r, "out_roll") as i16,
                t.get(r, "out_pitch") as i16,
                t.get(r, "out_yaw") as i16,
            );
            assert_eq!((out.roll, out.pitch, out.yaw), want, "tick {tick}");
            assert_eq!(out.thrust as f64, t.get(r, "out_thrust"), "tick {tick}");
            checked += 1;
            zero_thrust += usize::from(g("sp_thrust") == 0.0);
        }
        let m = power::legacy_mix(&out);
        let want_m = ["m1", "m2", "m3", "m4"].map(|c| t.get(r, c) as i32);
        assert_eq!(m, want_m, "tick {tick}");
        let (pwm, capped) = power::cap_units(&m, 0);
        let want_pwm = ["pwm1", "pwm2", "pwm3", "pwm4"].map(|c| t.get(r, c) as u16);
        assert_eq!(pwm, want_pwm, "tick {tick}");
        assert_eq!(capped, t.get(r, "capped") == 1.0, "tick {tick}");
    }
    assert_eq!(checked, 1500);
    assert_eq!(zero_thrust, 250);
}

/// The platform constants the power stage and the rate loop use are the firmware's.
#[test]
fn the_platform_constants_are_the_firmwares() {
    let text = std::fs::read_to_string(format!(
        "{}/tests/golden/constants.csv",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let value = |name: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{name},")))
            .unwrap_or_else(|| panic!("no {name}"))
            .parse()
            .unwrap()
    };
    let p = PowerConfig::default();
    // The firmware's constants are f32: equal to our f64 values rounded to f32.
    assert_eq!(
        value("thrust_min_n"),
        p.thrust_min_per_motor_n as f32 as f64
    );
    assert_eq!(
        value("thrust_max_n"),
        p.thrust_max_per_motor_n as f32 as f64
    );
    assert_eq!(value("attitude_hz"), RateLoopConfig::default().rate_hz);
    assert_eq!(value("main_loop_hz"), RateLoopConfig::default().gyro_hz);
}

/// The position controller's thrust: the firmware's `positionController` (100 Hz: position
/// PID -> vertical velocity setpoint, limited to 1.1 m/s -> velocity PID -> thrust in legacy
/// units, 36000 at hover, at least 20000) and the baseline's z path on the same state sequence.
/// (The roll and pitch path is not compared: the firmware closes its attitude loop at 500 Hz
/// and its commands in the trace are after its rate loop; the baseline runs at 100 Hz.)
#[test]
fn the_pid_baselines_thrust_is_the_firmwares() {
    use nanompc_quad::Vehicle;
    use nanompc_sim::baseline_pid::{CascadedPid, FW_THRUST_UNIT_N, PidConfig};
    use nanompc_sim::{Controller, State};
    use nanompc_traj::{Sample, Trajectory};
    struct Steps(Vec<([f64; 3], f64)>);
    impl Trajectory for Steps {
        fn sample(&self, t: f64) -> Sample {
            let k = ((t * 1000.0).round() as usize).min(self.0.len() - 1);
            Sample {
                pos: self.0[k].0,
                yaw: self.0[k].1.to_radians(),
                ..Sample::default()
            }
        }
    }
    let t = Trace::read("position_pid.csv");
    let reference = Steps(
        t.rows
            .iter()
            .map(|r| {
                (
                    [t.get(r, "sp_x"), t.get(r, "sp_y"), t.get(r, "sp_z")],
                    t.get(r, "sp_yaw_deg"),
                )
            })
            .collect(),
    );
    let mut pid = CascadedPid::new(PidConfig::firmware(Vehicle::CF21_BARE, 0.01));
    let mut worst = 0.0f64;
    let mut checked = 0;
    for r in &t.rows {
        let tick = t.get(r, "tick") as u64;
        if !tick.is_multiple_of(10) {
            continue;
        }
        let s = State {
            pos: [t.get(r, "x"), t.get(r, "y"), t.get(r, "z")],
            quat: [
                t.get(r, "qw"),
                t.get(r, "qx"),
                t.get(r, "qy"),
                t.get(r, "qz"),
            ],
            vel: [t.get(r, "vx"), t.get(r, "vy"), t.get(r, "vz")],
            rates: [0.0; 3],
        };
        let (cmd, _) = pid.step(tick as f64 / 1000.0, &s, &reference);
        let units = cmd.thrust_n / FW_THRUST_UNIT_N;
        worst = worst.max((units - t.get(r, "out_thrust")).abs());
        checked += 1;
    }
    eprintln!("position PID thrust: largest difference {worst:e} units of 65535");
    assert_eq!(checked, 300);
    // The firmware computes in f32, the baseline in f64: thrusts of ~35000 units agree to a
    // few f32 ulps (0.004 units each); bound 0.1 units, 1/20 of what one motor command changes.
    assert!(worst <= 0.1, "largest difference {worst} units");
}
