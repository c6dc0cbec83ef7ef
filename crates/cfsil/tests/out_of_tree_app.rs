//! The out-of-tree app as a Crazyflie user drives it, on the firmware's own code (with a checkout
//! named by `CRAZYFLIE_FIRMWARE`): the controller selected with `stabilizer.controller` through
//! the firmware's dispatcher, the app's parameters set as cflib sets them (a valid value taken, a
//! bad one refused with the old value put back and announced), and its log variables read by
//! group and name. One test: the controller's statics are process-wide.

#![allow(clippy::field_reassign_with_default)]

use nanompc_cf::convert::{FullState, full_state_setpoint};
use nanompc_cf::ffi;
use nanompc_cf::types::{Control, SensorData, Setpoint, State};
use nanompc_cfsil::log_port::LogError;
use nanompc_cfsil::{Firmware, FirmwareTree};
use std::path::Path;
use std::sync::atomic::Ordering;

fn position_setpoint(z: f32) -> Setpoint {
    full_state_setpoint(
        0,
        &FullState {
            pva_j: [[0.0, 0.0, z], [0.0; 3], [0.0; 3], [0.0; 3]],
            yaw_deg: 0.0,
            yaw_rate_deg_s: 0.0,
        },
    )
}

fn state_at(z: f32) -> State {
    let mut st = State::default();
    st.attitude_quaternion.w = 1.0;
    st.position.z = z;
    st
}

#[test]
fn selected_by_parameter_tuned_by_parameter_seen_in_logs() {
    let Some(dir) = std::env::var_os("CRAZYFLIE_FIRMWARE") else {
        eprintln!("CRAZYFLIE_FIRMWARE not set: the out-of-tree app's firmware run is skipped");
        return;
    };
    let tree = FirmwareTree::open(Path::new(&dir)).unwrap();
    let mut fw = Firmware::load_instance(&tree).unwrap();
    ffi::firmware::set_host_pid(Some(fw.host_pid()));
    fw.bind_out_of_tree().unwrap();
    assert!(fw.bind_out_of_tree().is_err(), "a second bind is refused");
    let oot = fw.controller_type_oot();
    assert_eq!(oot, 6, "ControllerTypeOot at 2a18fc29");

    // The TOC as cflib downloads it holds the app's parameters and stabilizer.controller.
    let toc = fw.param_toc().unwrap();
    let names: Vec<String> = toc
        .iter()
        .map(|e| format!("{}.{}", e.group, e.name))
        .collect();
    for n in [
        "stabilizer.controller",
        "nmpc.enable",
        "nmpc.mass",
        "nmpc.thrustMax",
        "nmpc.wPosXY",
    ] {
        assert!(names.contains(&n.to_string()), "{n} not in {names:?}");
    }
    assert_eq!(
        toc.len(),
        32,
        "13 + 18 of the app, 1 of the stabilizer: {names:?}"
    );

    // Boot: an out-of-tree image auto-selects OutOfTree (no other CONFIG_CONTROLLER_*).
    fw.stabilizer_init();
    assert_eq!(fw.controller_in_use(), (oot, "OutOfTree".to_string()));
    assert_eq!(fw.param_get("stabilizer", "controller").unwrap(), 6.0);
    assert_eq!(
        fw.console().1,
        "CONTROLLER: Using OutOfTree (6) controller\n"
    );
    assert_eq!(ffi::nmpc_task_init(), 0);

    let sensors = SensorData::default();
    let mut control = Control::default();
    let (sp, st) = (position_setpoint(1.0), state_at(0.9));
    let tick = |fw: &mut Firmware, control: &mut Control, t: u32| {
        fw.stabilizer_controller(control, &sp, &sensors, &st, t)
    };

    // Back to the PID with stabilizer.controller = 1: the dispatcher switches at the next tick
    // and the out-of-tree callback no longer runs (its decision counters stand still).
    fw.param_set("stabilizer", "controller", 1.0).unwrap();
    let decisions = |fw: &Firmware| {
        ["nPass", "nNmpc", "nLevel", "nOff"].map(|n| fw.log_get("nmpc", n).unwrap())
    };
    let before = decisions(&fw);
    tick(&mut fw, &mut control, 100);
    assert_eq!(fw.controller_in_use(), (1, "PID".to_string()));
    tick(&mut fw, &mut control, 101);
    assert_eq!(decisions(&fw), before);
    // SAFETY: the PID writes the legacy member.
    let pid_thrust = unsafe { control.u.legacy.thrust };
    assert!(
        pid_thrust > 30_000.0,
        "the firmware's PID flies the position setpoint: {control:?}"
    );

    // And to the NMPC with 6: the callback runs; before the first solution the motors are off.
    fw.param_set("stabilizer", "controller", f64::from(oot))
        .unwrap();
    tick(&mut fw, &mut control, 200);
    assert_eq!(fw.controller_in_use(), (oot, "OutOfTree".to_string()));
    let off = decisions(&fw)[3];
    assert_eq!(off, before[3] + 1.0);
    assert_eq!(ffi::nmpc_task_step(), 0);
    tick(&mut fw, &mut control, 201);
    assert_eq!(decisions(&fw)[1], before[1] + 1.0, "flown by the NMPC");

    // Log variables by group and name are the controller's own values.
    let log = &ffi::nmpc_log;
    assert_eq!(
        fw.log_get("nmpc", "solves").unwrap(),
        f64::from(log.solves.load(Ordering::Relaxed))
    );
    assert_eq!(fw.log_get("nmpc", "solves").unwrap(), 1.0);
    assert_eq!(fw.log_get("nmpc", "status").unwrap(), 0.0);
    assert_eq!(fw.log_get("nmpc", "mode").unwrap(), 1.0);
    let thrust = fw.log_get("nmpc", "thrust").unwrap();
    assert_eq!(thrust, f64::from(log.command().0));
    // 10 cm below the setpoint: more than the 27 g hover thrust (0.265 N = 36,180 of 65,535).
    assert!(thrust > 36_180.0, "{thrust}");
    assert_eq!(fw.log_get("nmpc", "nosuch"), None);

    // And streamed as cflib streams them: a log block of TOC ids created and started at 10 ms
    // through the log port (log.c's own task), its data packets decoded by the block's layout.
    let names = [
        "nmpc.solves",
        "nmpc.status",
        "nmpc.mode",
        "nmpc.thrust",
        "nmpc.traj",
        "nmpc.qpIters",
    ];
    let log_toc = fw.log_toc().unwrap();
    assert!(
        log_toc
            .iter()
            .any(|e| e.group == "nmpc" && e.name == "stepUs")
    );
    fw.set_time_us(1_000_000);
    let block = fw.log_block_create(1, &names).unwrap();
    assert_eq!(
        fw.log_block_create(1, &names),
        Err(LogError::Refused(17)),
        "EEXIST: block 1 exists"
    );
    assert!(matches!(
        fw.log_block_create(2, &["nmpc.nosuch"]),
        Err(LogError::Unknown(_))
    ));
    fw.log_block_start(1, 10).unwrap();
    fw.set_time_us(1_005_000);
    fw.log_tick();
    assert!(fw.log_data().is_empty(), "not due before 10 ms");
    fw.set_time_us(1_010_000);
    fw.log_tick();
    let packets = fw.log_data();
    assert_eq!(packets.len(), 1);
    let first = block.decode(&packets[0]).unwrap();
    assert_eq!(first.timestamp_ms, 1010);
    let own = |log: &nanompc_cf::log_vars::LogVars| {
        vec![
            f64::from(log.solves.load(Ordering::Relaxed)),
            f64::from(log.status.load(Ordering::Relaxed)),
            f64::from(log.mode.load(Ordering::Relaxed)),
            f64::from(log.command().0),
            f64::from(log.traj.load(Ordering::Relaxed)),
            f64::from(log.qp_iters.load(Ordering::Relaxed)),
        ]
    };
    assert_eq!(first.values, own(log));
    assert_eq!(first.values[..3], [1.0, 0.0, 1.0]);
    // The next period: a new solve and tick are in the next packet.
    assert_eq!(ffi::nmpc_task_step(), 0);
    tick(&mut fw, &mut control, 202);
    fw.set_time_us(1_020_000);
    fw.log_tick();
    let next = block.decode(&fw.log_data()[0]).unwrap();
    assert_eq!((next.timestamp_ms, next.values[0]), (1020, 2.0));
    assert_eq!(next.values, own(log));
    fw.log_block_stop(1).unwrap();
    fw.set_time_us(1_100_000);
    fw.log_tick();
    assert!(fw.log_data().is_empty(), "stopped");

    // A valid value is taken: read back, and in force in the controller.
    fw.param_set("nmpc", "mass", 0.031).unwrap();
    assert_eq!(fw.param_get("nmpc", "mass").unwrap(), f64::from(0.031f32));
    let mut p = nanompc_cf::params::Params::DEFAULT;
    // SAFETY: writes one Params.
    unsafe { ffi::nmpc_get_params(&mut p) };
    assert_eq!(p.mass_kg, 0.031);
    let (updates0, _, _) = fw.param_updates();

    // An invalid value (thrust cap 0.6 N above the firmware's 0.48 N) is refused: the old value
    // is put back and announced to the clients, the controller keeps the old one.
    fw.param_set("nmpc", "thrustMax", 0.6).unwrap();
    let kept = f64::from(nanompc_cf::params::Params::DEFAULT.thrust_max_n);
    assert_eq!(fw.param_get("nmpc", "thrustMax").unwrap(), kept);
    // SAFETY: as above.
    unsafe { ffi::nmpc_get_params(&mut p) };
    assert_eq!(
        p.thrust_max_n,
        nanompc_cf::params::Params::DEFAULT.thrust_max_n
    );
    assert_eq!(p.mass_kg, 0.031, "the earlier change stays");
    let (updates, id, value) = fw.param_updates();
    assert_eq!(updates, updates0 + 1, "one announcement");
    let entry = toc.iter().find(|e| e.name == "thrustMax").unwrap();
    assert_eq!(id, entry.id);
    assert_eq!(f64::from(f32::from_le_bytes(value)), kept);

    // A value outside the type is refused before it is sent; an unknown name is named.
    assert!(fw.param_set("nmpc", "enable", 300.0).is_err());
    let e = fw.param_set("nmpc", "nosuch", 1.0).unwrap_err();
    assert!(e.to_string().contains("nmpc.nosuch"), "{e}");

    // Persistent parameters as cflib stores them: the mass in force (0.031) stored; at a boot
    // the firmware loads it and the app checks the stored set: taken.
    let in_force = || {
        let mut p = nanompc_cf::params::Params::DEFAULT;
        // SAFETY: writes one Params.
        unsafe { ffi::nmpc_get_params(&mut p) };
        p
    };
    assert!(
        fw.param_persistent("nmpc", "enable", true).is_err(),
        "not persistent"
    );
    fw.param_persistent("nmpc", "mass", true).unwrap();
    fw.param_set("nmpc", "mass", 0.027).unwrap();
    assert!(fw.param_boot());
    assert_eq!(fw.param_get("nmpc", "mass").unwrap(), f64::from(0.031f32));
    assert_eq!(in_force().mass_kg, 0.031);
    // Each value valid when stored, the stored set not (thrustMax 0.40 N < 1.2 x 40 g x g):
    // refused as a set at the boot, the values in force stay and are put back.
    fw.param_set("nmpc", "thrustMax", 0.40).unwrap();
    fw.param_persistent("nmpc", "thrustMax", true).unwrap();
    fw.param_set("nmpc", "thrustMax", 0.48).unwrap();
    fw.param_set("nmpc", "mass", 0.040).unwrap();
    fw.param_persistent("nmpc", "mass", true).unwrap();
    fw.param_set("nmpc", "mass", 0.031).unwrap();
    assert!(!fw.param_boot());
    assert_eq!(fw.param_get("nmpc", "mass").unwrap(), f64::from(0.031f32));
    assert_eq!(
        fw.param_get("nmpc", "thrustMax").unwrap(),
        f64::from(0.48f32)
    );
    let p = in_force();
    assert_eq!((p.mass_kg, p.thrust_max_n), (0.031, 0.48));
    fw.param_persistent("nmpc", "thrustMax", false).unwrap();
    fw.param_persistent("nmpc", "mass", false).unwrap();
    assert!(fw.param_boot(), "nothing stored: the values in force");

    // Obstacles from a PC: written field by field, taken when seq changes, logged.
    for (name, v) in [
        ("x0", 1.5),
        ("y0", 0.5),
        ("z0", 1.0),
        ("r0", 0.3),
        ("n", 1.0),
    ] {
        fw.param_set("nmpcObs", name, v).unwrap();
    }
    assert_eq!(
        fw.log_get("nmpcObs", "n").unwrap(),
        0.0,
        "not committed yet"
    );
    fw.param_set("nmpcObs", "seq", 1.0).unwrap();
    assert_eq!(fw.log_get("nmpcObs", "n").unwrap(), 1.0);
    assert_eq!(fw.log_get("nmpcObs", "seq").unwrap(), 1.0);
    assert_eq!(fw.log_get("nmpcObs", "x0").unwrap(), 1.5);
    assert_eq!(fw.log_get("nmpcObs", "r0").unwrap(), f64::from(0.3f32));
    let inforce = ffi::OBSTACLES.latest();
    assert_eq!((inforce.n, inforce.obs[1]), (1, 0.5));
    // A radius of 7 m is refused at the commit: the set in force stays, the written values are
    // put back and announced.
    let (before_updates, _, _) = fw.param_updates();
    fw.param_set("nmpcObs", "r0", 7.0).unwrap();
    fw.param_set("nmpcObs", "seq", 2.0).unwrap();
    assert_eq!(fw.param_get("nmpcObs", "r0").unwrap(), f64::from(0.3f32));
    assert_eq!(fw.param_get("nmpcObs", "seq").unwrap(), 1.0);
    assert_eq!(fw.log_get("nmpcObs", "refused").unwrap(), 1.0);
    assert_eq!(fw.log_get("nmpcObs", "seq").unwrap(), 1.0);
    assert_eq!(ffi::OBSTACLES.latest(), inforce);
    assert_eq!(
        fw.param_updates().0,
        before_updates + 2,
        "r0 and seq announced"
    );

    // enable 0 through the parameter: every setpoint goes to the PID.
    fw.param_set("nmpc", "enable", 0.0).unwrap();
    let pass = decisions(&fw)[0];
    tick(&mut fw, &mut control, 300);
    assert_eq!(decisions(&fw)[0], pass + 1.0);
    let (asserts, file) = fw.assertions_failed();
    assert_eq!(asserts, 0, "a firmware assertion failed in {file}");
    ffi::firmware::set_host_pid(None);
}
