//! With a checkout (`CRAZYFLIE_FIRMWARE`): the out-of-tree controller on the firmware's own
//! high-level commander, as a cflib script drives it: `takeoff` and `go_to` (planned inside the
//! commander, so the horizon is the setpoint's), then an uploaded trajectory (the horizon from
//! its pieces), started again with a time scale and reversed (the horizon still from its
//! pieces). The vehicle follows the setpoints exactly (no plant): this checks which horizon
//! each command gets and that the controller flies them all, not how well. One test: the
//! controller's statics are process-wide.

#![allow(clippy::field_reassign_with_default)]

use nanompc_cf::ffi;
use nanompc_cf::types::{Control, SensorData, Setpoint, State};
use nanompc_cfsil::{Firmware, FirmwareTree, hlc};
use std::path::Path;
use std::sync::atomic::Ordering;

/// Runs the stabilizer's commander and controller path from `from_ms` to `to_ms` with the state
/// on the setpoint; the NMPC every 20 ms. Returns the steps whose horizon came from the uploaded
/// trajectory and the steps run.
fn run(
    fw: &mut Firmware,
    sp: &mut Setpoint,
    st: &mut State,
    from_ms: u32,
    to_ms: u32,
) -> (u32, u32) {
    let sensors = SensorData::default();
    let mut control = Control::default();
    let (mut traj, mut steps) = (0, 0);
    for t in from_ms..to_ms {
        fw.set_time_us(u64::from(t) * 1000);
        let mut next = *sp;
        if fw.hlc_setpoint(&mut next, st, t) {
            *sp = next;
        }
        st.position = sp.position;
        st.velocity = sp.velocity;
        fw.stabilizer_controller(&mut control, sp, &sensors, st, t);
        if t % 20 == 0 {
            assert_eq!(ffi::nmpc_task_step(), 0, "at {t} ms");
            steps += 1;
            traj += u32::from(ffi::nmpc_log.traj.load(Ordering::Relaxed));
        }
    }
    (traj, steps)
}

#[test]
fn takeoff_go_to_and_an_uploaded_trajectory_from_the_high_level_commander() {
    let Some(dir) = std::env::var_os("CRAZYFLIE_FIRMWARE") else {
        eprintln!("CRAZYFLIE_FIRMWARE not set: the commander's run is skipped");
        return;
    };
    let tree = FirmwareTree::open(Path::new(&dir)).unwrap();
    let mut fw = Firmware::load_instance(&tree).unwrap();
    ffi::firmware::set_host_pid(Some(fw.host_pid()));
    ffi::firmware::set_host_trajectory_reader(Some(fw.host_trajectory_reader()));
    fw.bind_out_of_tree().unwrap();
    fw.stabilizer_init();
    assert_eq!(ffi::nmpc_task_init(), 0);
    fw.hlc_init();
    let mut st = State::default();
    st.attitude_quaternion.w = 1.0;
    let mut sp = Setpoint::default();

    fw.set_time_us(0);
    fw.hlc_takeoff(1.0, 2.0).unwrap();
    let (traj, steps) = run(&mut fw, &mut sp, &mut st, 0, 2500);
    assert_eq!((traj, steps), (0, 125), "take-off: the setpoint's horizon");
    assert!((sp.position.z - 1.0).abs() < 1e-3, "{:?}", sp.position);

    fw.hlc_go_to([1.0, 0.0, 1.0], 0.0, 2.0, false).unwrap();
    let (traj, _) = run(&mut fw, &mut sp, &mut st, 2500, 5000);
    assert_eq!(traj, 0, "go-to: the setpoint's horizon");
    assert!((sp.position.x - 1.0).abs() < 1e-3, "{:?}", sp.position);

    // The reference helix (radius 1 m about the origin, from (1, 0, 1) m) uploaded and started.
    let pieces = hlc::pieces_of(&nanompc_traj::Helix::REFERENCE, 12.0, hlc::MAX_PIECES);
    fw.hlc_upload(1, &pieces).unwrap();
    fw.hlc_start(1, 1.0, false, false).unwrap();
    let (traj, steps) = run(&mut fw, &mut sp, &mut st, 5000, 15000);
    // Located from its first moving setpoint on: all steps but the first.
    assert!(
        traj >= steps - 1,
        "{traj} of {steps} steps on the uploaded trajectory"
    );
    let l = &ffi::nmpc_log;
    assert_eq!(l.failures.load(Ordering::Relaxed), 0);
    assert_eq!(l.mode.load(Ordering::Relaxed), 1, "the NMPC flies");
    // Off once: the first tick, before the first solution (no blind hover thrust); never level.
    let d = l.decision_counts();
    assert_eq!((d[0], d[2], d[3]), (0, 0, 1), "{d:?}");
    assert_eq!(d[1], 14_999, "every other tick flown by the NMPC");

    // The same pieces started again where the helix ended (relative), 1.5 times slower: the
    // planner stretches their time, and the horizon still comes from them (the tracker finds
    // the rate from the setpoints).
    let (_, _) = run(&mut fw, &mut sp, &mut st, 15000, 17500);
    fw.hlc_start(1, 1.5, true, false).unwrap();
    let (traj, steps) = run(&mut fw, &mut sp, &mut st, 17500, 23500);
    assert!(traj >= steps - 1, "time scale 1.5: {traj} of {steps} steps");
    // Then reversed from there, 0.8 times the time (faster): from the last piece backwards.
    fw.hlc_start(1, 0.8, true, true).unwrap();
    let (traj, steps) = run(&mut fw, &mut sp, &mut st, 23500, 29500);
    assert!(
        traj >= steps - 1,
        "reversed, time scale 0.8: {traj} of {steps} steps"
    );
    assert_eq!(l.failures.load(Ordering::Relaxed), 0);
    let d = l.decision_counts();
    assert_eq!((d[0], d[2], d[3]), (0, 0, 1), "{d:?}");
}
