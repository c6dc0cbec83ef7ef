//! With a checkout (`CRAZYFLIE_FIRMWARE`): a user's whole script (takeoff, go_to,
//! start_trajectory with a time scale, land) through the firmware's high-level commander on the
//! firmware-in-the-loop plant, flown by the out-of-tree NMPC (selected with
//! `stabilizer.controller` = 6) and by the firmware's PID and Mellinger controllers. One test:
//! the out-of-tree controller's statics are process-wide.

use nanompc_cfsil::flight::Flyer;
use nanompc_cfsil::script::{Script, fly_script};
use nanompc_cfsil::stabilizer::Positioning;
use nanompc_cfsil::{ControllerKind, FirmwareTree};
use nanompc_sim::plant13::PlantConfig;
use std::path::Path;

/// Bounds: each phase's RMS error of the out-of-tree NMPC measured at crazyflie-firmware
/// 2a18fc29 (docs/realism.md) with a margin of 2.5 to 3 times (the flight is deterministic, seed
/// 1; the margin covers another C compiler's or libm's rounding through 25 s of closed loop),
/// so a regression to the constant-acceleration horizon (4.2 / 12.9 mm on takeoff / go_to) or
/// a 10x one fails. Against the firmware's Mellinger on the same script: better in every phase,
/// at less than half of Mellinger's on takeoff, go_to and the trajectory (measured 0.13, 0.40,
/// 0.29; land 0.62).
#[test]
fn a_users_script_through_the_high_level_commander() {
    let Some(dir) = std::env::var_os("CRAZYFLIE_FIRMWARE") else {
        eprintln!("CRAZYFLIE_FIRMWARE not set: the script's flights are skipped");
        return;
    };
    let tree = FirmwareTree::open(Path::new(&dir)).unwrap();
    let script = Script::takeoff_figure8_land(1.25);
    let mut rms = Vec::new();
    for flyer in [
        Flyer::OutOfTree,
        Flyer::Onboard(ControllerKind::Pid),
        Flyer::Onboard(ControllerKind::Mellinger),
    ] {
        let f = fly_script(
            flyer,
            &script,
            &PlantConfig::default(),
            Positioning::default(),
            1,
            &tree,
        )
        .unwrap();
        assert!(f.crash.is_none(), "{}: {:?}", flyer.name(), f.crash);
        assert_eq!((f.kalman_resets, f.firmware_asserts), (0, 0));
        let sent: Vec<f64> = script.commands.iter().map(|c| c.0).collect();
        assert_eq!(f.log.issued.len(), sent.len());
        for (got, want) in f.log.issued.iter().zip(&sent) {
            assert!((got - want).abs() < 1e-6, "{}: {got} s", flyer.name());
        }
        for p in &f.phases {
            eprintln!(
                "{:>26} {:>17} {:5.1}-{:5.1} s: rms {:6.1} mm, max {:6.1} mm",
                flyer.name(),
                p.command,
                p.from_s,
                p.to_s,
                p.rms_m * 1e3,
                p.max_m * 1e3
            );
        }
        if flyer == Flyer::OutOfTree {
            // The trajectory's horizon from its pieces (time scale 1.25) from its first moving
            // setpoint on; takeoff, go_to and land from the setpoint.
            let on = |from: f64, to: f64| {
                let s: Vec<u8> = (f.log.samples.iter())
                    .filter(|s| s.t_s >= from && s.t_s < to)
                    .map(|s| s.traj)
                    .collect();
                (s.iter().filter(|&&t| t == 1).count(), s.len())
            };
            assert_eq!(on(0.0, 6.0).0, 0);
            // Figure8-fast starts from rest: the tracker locates it at its first setpoint of
            // 5 cm/s, 0.9 s of flight into its ramp (measured), and follows it to its end.
            let first = (f.log.samples.iter())
                .find(|s| s.t_s >= 6.0 && s.traj == 1)
                .map_or(f64::INFINITY, |s| s.t_s);
            assert!(first < 7.2, "located at {first} s");
            let (tracked, n) = on(first, 21.0);
            assert_eq!(tracked, n, "{tracked} of {n} samples on the pieces");
            assert_eq!(on(22.1, script.duration_s).0, 0);
            let log = &nanompc_cf::ffi::nmpc_log;
            assert_eq!(log.failures.load(std::sync::atomic::Ordering::Relaxed), 0);
            assert_eq!(log.decision_counts()[2], 0, "never the level fallback");
        }
        rms.push(f.phases.iter().map(|p| p.rms_m).collect::<Vec<_>>());
    }
    let (nmpc, mellinger) = (&rms[0], &rms[2]);
    for (k, bound) in [0.003, 0.010, 0.030, 0.030].into_iter().enumerate() {
        assert!(nmpc[k] < bound, "phase {k}: {} m", nmpc[k]);
    }
    for k in 0..3 {
        assert!(
            nmpc[k] < 0.5 * mellinger[k],
            "phase {k}: {nmpc:?} {mellinger:?}"
        );
    }
}
