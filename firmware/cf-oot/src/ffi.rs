//! The C ABI: the firmware's out-of-tree controller entry points, the NMPC task's functions, the
//! parameters' validated setter and getter, and the storage of the parameter and log tables
//! (declared in include/nanompc_cf.h; the list of exported names is app/keep-symbols.txt).
//!
//! Threading contract (also in the header): `controllerOutOfTree*` are called by the stabilizer
//! task only; `nmpc_task_init`, `nmpc_task_step` by the app task only; `nmpc_set_params` and
//! `nmpc_get_params` from any task (in practice the parameter task's callback).

use crate::fallback::Limits;
use crate::glue::{Glue, SetParamsError, Task, callback, status};
use crate::log_vars::LogVars;
use crate::obstacles::{ObstacleExchange, ObstacleLog, Obstacles};
use crate::params::Params;
use crate::types::{Control, SensorData, Setpoint, State};
use crate::{BUFFER_LEN, CONFIG};
use core::cell::UnsafeCell;
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicU8, Ordering};
use nanompc_onboard::OnboardNmpc;

/// `nmpc_log_t nmpc_log`: the log variables (the log group `nmpc` points at its fields).
#[unsafe(no_mangle)]
#[allow(non_upper_case_globals)]
pub static nmpc_log: LogVars = LogVars::new();

/// The storage of the parameter table (`nmpc_params_t nmpc_params`).
#[repr(transparent)]
#[derive(Debug)]
pub struct ParamStorage(UnsafeCell<Params>);
// SAFETY: Rust code never reads or writes it except through the pointers the C side passes to
// nmpc_set_params / nmpc_get_params; the firmware's parameter task owns it.
unsafe impl Sync for ParamStorage {}

/// `nmpc_params_t nmpc_params`: where the parameter group `nmpc` stores its values (the
/// firmware's parameter code writes it, then calls the group's callback, which passes it to
/// `nmpc_set_params`). Starts at the defaults.
#[unsafe(no_mangle)]
#[allow(non_upper_case_globals)]
pub static nmpc_params: ParamStorage = ParamStorage(UnsafeCell::new(Params::DEFAULT));

/// `nmpc_obs_log_t nmpc_obs_log`: the log variables of the obstacles (log group `nmpcObs`).
#[unsafe(no_mangle)]
#[allow(non_upper_case_globals)]
pub static nmpc_obs_log: ObstacleLog = ObstacleLog::new();

/// The storage of the obstacle parameters (`nmpc_obstacles_t nmpc_obstacles`).
#[repr(transparent)]
#[derive(Debug)]
pub struct ObstacleStorage(UnsafeCell<Obstacles>);
// SAFETY: as ParamStorage: only the firmware's parameter task touches it, through the pointers
// it passes to nmpc_set_obstacles / nmpc_get_obstacles.
unsafe impl Sync for ObstacleStorage {}

/// `nmpc_obstacles_t nmpc_obstacles`: where the parameter group `nmpcObs` stores its values.
#[unsafe(no_mangle)]
#[allow(non_upper_case_globals)]
pub static nmpc_obstacles: ObstacleStorage = ObstacleStorage(UnsafeCell::new(Obstacles {
    obs: [0.0; 16],
    seq: 0,
    n: 0,
}));

/// The obstacles in force, for the controller.
pub static OBSTACLES: ObstacleExchange<'static> = ObstacleExchange::new(&nmpc_obs_log);

static GLUE: Glue<'static> = Glue::new(
    Limits {
        stale_level_ms: 100,
        stale_off_ms: 2000,
    },
    &nmpc_log,
)
.with_obstacles(&OBSTACLES);

struct Slot(UnsafeCell<MaybeUninit<Task<&'static mut [f32], crate::Rows>>>);
// SAFETY: accessed by the app task only (the threading contract), after TASK_STATE says so.
unsafe impl Sync for Slot {}
struct Buffer(UnsafeCell<[f32; BUFFER_LEN]>);
// SAFETY: handed to the controller once, by nmpc_task_init, guarded by TASK_STATE.
unsafe impl Sync for Buffer {}

static TASK: Slot = Slot(UnsafeCell::new(MaybeUninit::uninit()));
static BUFFER: Buffer = Buffer(UnsafeCell::new([0.0; BUFFER_LEN]));
/// 0: not built, 1: building, 2: ready, 3: failed.
static TASK_STATE: AtomicU8 = AtomicU8::new(0);

#[cfg(target_os = "none")]
mod firmware {
    use crate::types::{Control, SensorData, Setpoint, State};
    unsafe extern "C" {
        fn controllerPidInit();
        fn controllerPid(
            control: *mut Control,
            setpoint: *const Setpoint,
            sensors: *const SensorData,
            state: *const State,
            stabilizer_step: u32,
        );
        fn assertFail(exp: *mut core::ffi::c_char, file: *mut core::ffi::c_char, line: i32);
        fn usecTimestamp() -> u64;
        fn crtpCommanderHighLevelReadTrajectory(offset: u32, length: u32, dest: *mut u8) -> bool;
    }

    /// The high-level commander's trajectory memory (`length` bytes from `offset`).
    ///
    /// # Safety
    /// `dest` valid for `length` bytes of writes.
    pub unsafe fn read_trajectory(offset: u32, length: u32, dest: *mut u8) -> bool {
        // SAFETY: the firmware checks the range against its memory and copies `length` bytes
        // to `dest` (the caller's contract).
        unsafe { crtpCommanderHighLevelReadTrajectory(offset, length, dest) }
    }

    /// The firmware's microsecond clock.
    pub fn now_us() -> u64 {
        // SAFETY: reads the firmware's timer; callable from any task.
        unsafe { usecTimestamp() }
    }

    pub fn pid_init() {
        // SAFETY: the firmware's PID controller initialisation, called from the stabilizer's
        // controller initialisation like the firmware's own controllers.
        unsafe { controllerPidInit() }
    }

    /// # Safety
    /// Pointers as the firmware passes them to a controller.
    pub unsafe fn pid(
        control: *mut Control,
        sp: &Setpoint,
        sensors: *const SensorData,
        state: *const State,
        step: u32,
    ) {
        // SAFETY: forwarded from the firmware's own call, with a setpoint on this stack.
        unsafe { controllerPid(control, sp, sensors, state, step) }
    }

    /// A panic in the controller (there should be none) stops the motors and resets the MCU
    /// through the firmware's assertion handler.
    #[panic_handler]
    fn panic(_: &core::panic::PanicInfo) -> ! {
        // SAFETY: the firmware's assertion handler takes two C strings and a line; it does not
        // return on a flight build (it stops the motors and resets).
        unsafe {
            assertFail(
                c"nanompc panic".as_ptr() as *mut _,
                c"nanompc-cf".as_ptr() as *mut _,
                0,
            )
        };
        loop {
            core::hint::spin_loop();
        }
    }
}

#[cfg(not(target_os = "none"))]
pub mod firmware {
    //! Host stand-ins for the firmware's functions. By default they record what the controller
    //! handed on (for the glue's tests); with [`set_host_pid`] they call a host build of the
    //! firmware's own PID controller (the firmware-in-the-loop plant, nanompc-cfsil).
    use crate::types::{Control, SensorData, Setpoint, State, control_mode};
    use std::sync::Mutex;

    /// The last setpoint handed to the PID and its stabilizer step.
    pub static LAST_PID_CALL: Mutex<Option<(Setpoint, u32)>> = Mutex::new(None);

    /// A microsecond clock from the start of the process.
    pub fn now_us() -> u64 {
        static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
        START
            .get_or_init(std::time::Instant::now)
            .elapsed()
            .as_micros() as u64
    }

    /// The firmware's `controllerPidInit` and `controllerPid`, from a host build of it.
    #[derive(Clone, Copy, Debug)]
    pub struct HostPid {
        /// `void controllerPidInit(void)`.
        pub init: unsafe extern "C" fn(),
        /// `void controllerPid(control_t *, const setpoint_t *, const sensorData_t *,
        /// const state_t *, stabilizerStep_t)`.
        pub pid: unsafe extern "C" fn(
            *mut Control,
            *const Setpoint,
            *const SensorData,
            *const State,
            u32,
        ),
    }

    static HOST_PID: Mutex<Option<HostPid>> = Mutex::new(None);

    /// `bool crtpCommanderHighLevelReadTrajectory(uint32_t, uint32_t, uint8_t *)` of a host build.
    pub type ReadTrajectory = unsafe extern "C" fn(u32, u32, *mut u8) -> bool;

    static HOST_TRAJECTORY: Mutex<Option<ReadTrajectory>> = Mutex::new(None);

    /// Reads the trajectory memory through `read` (None: an empty memory).
    pub fn set_host_trajectory_reader(read: Option<ReadTrajectory>) {
        if let Ok(mut g) = HOST_TRAJECTORY.lock() {
            *g = read;
        }
    }

    /// The host build's trajectory memory, or an empty one.
    ///
    /// # Safety
    /// `dest` valid for `length` bytes of writes.
    pub unsafe fn read_trajectory(offset: u32, length: u32, dest: *mut u8) -> bool {
        match HOST_TRAJECTORY.lock().ok().and_then(|g| *g) {
            // SAFETY: the host build's function with the firmware's contract; `dest` holds
            // `length` bytes (the caller's contract).
            Some(f) => unsafe { f(offset, length, dest) },
            None => false,
        }
    }

    /// Routes the controller's PID calls to `pid` (None: back to recording).
    pub fn set_host_pid(pid: Option<HostPid>) {
        if let Ok(mut g) = HOST_PID.lock() {
            *g = pid;
        }
    }

    fn host_pid() -> Option<HostPid> {
        HOST_PID.lock().ok().and_then(|g| *g)
    }

    pub(crate) fn pid_init() {
        if let Some(h) = host_pid() {
            // SAFETY: the host build's initialisation, which takes no arguments.
            unsafe { (h.init)() }
        }
    }

    /// # Safety
    /// `control` valid for writes; the other pointers valid for reads (as the firmware passes
    /// them).
    pub(crate) unsafe fn pid(
        control: *mut Control,
        sp: &Setpoint,
        sensors: *const SensorData,
        state: *const State,
        step: u32,
    ) {
        if let Ok(mut g) = LAST_PID_CALL.lock() {
            *g = Some((*sp, step));
        }
        match host_pid() {
            // SAFETY: forwarded pointers (the caller's contract) and our setpoint.
            Some(h) => unsafe { (h.pid)(control, sp, sensors, state, step) },
            // SAFETY: the caller's contract.
            None => unsafe { (*control).control_mode = control_mode::LEGACY },
        }
    }
}

/// `void controllerOutOfTreeInit(void)`: initialises the PID controller underneath.
#[unsafe(no_mangle)]
pub extern "C" fn controllerOutOfTreeInit() {
    firmware::pid_init();
}

/// `bool controllerOutOfTreeTest(void)`: always true (the NMPC task reports its own state; until
/// it runs, position setpoints stop the motors and all others go to the PID).
#[unsafe(no_mangle)]
pub extern "C" fn controllerOutOfTreeTest() -> bool {
    true
}

/// `void controllerOutOfTree(control_t *, const setpoint_t *, const sensorData_t *,
/// const state_t *, const stabilizerStep_t)`.
///
/// # Safety
/// The firmware's pointers: valid for the call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn controllerOutOfTree(
    control: *mut Control,
    setpoint: *const Setpoint,
    sensors: *const SensorData,
    state: *const State,
    stabilizer_step: u32,
) {
    if control.is_null() || setpoint.is_null() || state.is_null() {
        return;
    }
    // SAFETY: non-null pointers from the firmware, valid for the call; every bit pattern of the
    // mirrored structs is a valid value (enums and bools are u8).
    let (sp, st) = unsafe { (&*setpoint, &*state) };
    let (out, _) = callback(&GLUE, sp, st, stabilizer_step);
    // SAFETY: forwarded pointers, our setpoint on this stack.
    unsafe { firmware::pid(control, &out, sensors, state, stabilizer_step) };
}

/// `int32_t nmpc_task_init(void)`: builds the controller in its static memory (app task).
#[unsafe(no_mangle)]
pub extern "C" fn nmpc_task_init() -> i32 {
    if TASK_STATE
        .compare_exchange(0, 1, Ordering::AcqRel, Ordering::Acquire)
        .is_err()
    {
        return if TASK_STATE.load(Ordering::Acquire) == 2 {
            status::OK
        } else {
            status::ERR_NOT_INITIALIZED
        };
    }
    // SAFETY: TASK_STATE went 0 -> 1 here, once: nobody else holds the buffer or the slot.
    let buf: &'static mut [f32] = unsafe { &mut *BUFFER.0.get() };
    match OnboardNmpc::new(&CONFIG, buf) {
        Ok(c) => {
            let task = Task::new(c).with_trajectory_memory(firmware::read_trajectory);
            // SAFETY: as above.
            unsafe { (*TASK.0.get()).write(task) };
            TASK_STATE.store(2, Ordering::Release);
            status::OK
        }
        Err(_) => {
            TASK_STATE.store(3, Ordering::Release);
            status::ERR_NOT_INITIALIZED
        }
    }
}

/// `int32_t nmpc_task_step(void)`: one RTI step (app task, at the NMPC's rate).
#[unsafe(no_mangle)]
pub extern "C" fn nmpc_task_step() -> i32 {
    if TASK_STATE.load(Ordering::Acquire) != 2 {
        return status::ERR_NOT_INITIALIZED;
    }
    // SAFETY: initialised (state 2); only the app task calls this function.
    let task = unsafe { (*TASK.0.get()).assume_init_mut() };
    task.step(&GLUE, firmware::now_us)
}

/// `int32_t nmpc_set_params(const nmpc_params_t *params)`: checks the values as a whole and makes
/// them the parameters in force (`NMPC_OK`); a value out of its range gives `NMPC_ERR_ARGS`,
/// another task setting parameters at the same moment `NMPC_BUSY`, and nothing changes.
///
/// # Safety
/// `params` valid for reads (or null: `NMPC_ERR_ARGS`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_set_params(params: *const Params) -> i32 {
    if params.is_null() {
        return status::ERR_ARGS;
    }
    // SAFETY: the caller's contract; every bit pattern is a valid Params (f32s and a u8).
    let p = unsafe { params.read() };
    match GLUE.set_params(&p) {
        Ok(()) => status::OK,
        Err(SetParamsError::Refused(_)) => status::ERR_ARGS,
        Err(SetParamsError::Busy) => status::BUSY,
    }
}

/// `void nmpc_get_params(nmpc_params_t *out)`: the parameters in force.
///
/// # Safety
/// `out` valid for writes (or null: ignored).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_get_params(out: *mut Params) {
    if out.is_null() {
        return;
    }
    // SAFETY: the caller's contract.
    unsafe { out.write(GLUE.params()) };
}

/// `int32_t nmpc_set_obstacles(const nmpc_obstacles_t *obstacles)`: commits a set of obstacles
/// (checked as a whole: `NMPC_OK`; a value out of its range `NMPC_ERR_ARGS`; another setter at
/// the same moment `NMPC_BUSY`; on an error nothing changes).
///
/// # Safety
/// `obstacles` valid for reads (or null: `NMPC_ERR_ARGS`).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_set_obstacles(obstacles: *const Obstacles) -> i32 {
    if obstacles.is_null() {
        return status::ERR_ARGS;
    }
    // SAFETY: the caller's contract; every bit pattern is a valid Obstacles.
    let o = unsafe { obstacles.read() };
    match OBSTACLES.commit(&o) {
        Ok(()) => status::OK,
        Err(Some(_)) => status::ERR_ARGS,
        Err(None) => status::BUSY,
    }
}

/// `void nmpc_get_obstacles(nmpc_obstacles_t *out)`: the set in force.
///
/// # Safety
/// `out` valid for writes (or null: ignored).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn nmpc_get_obstacles(out: *mut Obstacles) {
    if out.is_null() {
        return;
    }
    // SAFETY: the caller's contract.
    unsafe { out.write(OBSTACLES.latest()) };
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::types::{Quaternion, Vec3, mode};

    /// The exported functions end to end, as the firmware calls them (one test: the statics are
    /// process-wide).
    #[test]
    fn c_abi_end_to_end() {
        assert!(controllerOutOfTreeTest());
        controllerOutOfTreeInit();
        assert_eq!(nmpc_task_step(), status::ERR_NOT_INITIALIZED);
        assert_eq!(nmpc_task_init(), status::OK);
        assert_eq!(nmpc_task_init(), status::OK, "idempotent");
        assert_eq!(nmpc_task_step(), status::NO_STATE);

        let mut sp = Setpoint::default();
        sp.position = Vec3 {
            timestamp: 0,
            x: 0.0,
            y: 0.0,
            z: 1.0,
        };
        sp.mode.x = mode::ABS;
        sp.mode.y = mode::ABS;
        sp.mode.z = mode::ABS;
        sp.mode.yaw = mode::ABS;
        let mut st = State::default();
        st.attitude_quaternion = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        };
        st.position.z = 0.9;
        let sensors = SensorData::default();
        let mut control = Control::default();
        // SAFETY: valid pointers to locals.
        unsafe { controllerOutOfTree(&mut control, &sp, &sensors, &st, 500) };
        let (handed, step) = firmware::LAST_PID_CALL.lock().unwrap().unwrap();
        assert_eq!(step, 500);
        assert_eq!(handed.thrust, 0.0, "no solution yet: motors off");
        assert_eq!(nmpc_task_step(), status::OK);
        // SAFETY: as above.
        unsafe { controllerOutOfTree(&mut control, &sp, &sensors, &st, 501) };
        let (handed, _) = firmware::LAST_PID_CALL.lock().unwrap().unwrap();
        assert_eq!(handed.mode.roll, mode::VELOCITY);
        assert_eq!(handed.mode.z, mode::DISABLE);
        // 10 cm below the setpoint: more than hover thrust.
        assert!(handed.thrust > crate::convert::thrust_to_cmd(0.027 * 9.81));
        let l = &nmpc_log;
        assert_eq!(l.solves.load(Ordering::Relaxed), 1);
        assert_eq!(l.status.load(Ordering::Relaxed), status::OK);
        assert_eq!(l.decision_counts(), [0, 1, 0, 1]);
        assert_eq!(l.mode.load(Ordering::Relaxed), 1);
        assert_eq!(l.command().0, handed.thrust);
        assert_eq!(l.command().1[1], handed.attitude_rate.pitch);
        // SAFETY: null is ignored.
        unsafe { controllerOutOfTree(core::ptr::null_mut(), &sp, &sensors, &st, 502) };

        // The parameters as the firmware's parameter code and the app's callback use them: the
        // value is written into the storage, then handed to nmpc_set_params.
        let storage = nmpc_params.0.get();
        // SAFETY: the test is the only user of the storage (one test owns the statics).
        unsafe {
            assert_eq!(*storage, Params::DEFAULT);
            (*storage).thrust_max_n = 0.6; // above the firmware's 0.48 N: refused
            assert_eq!(nmpc_set_params(storage), status::ERR_ARGS);
            nmpc_get_params(storage);
            assert_eq!(*storage, Params::DEFAULT, "the accepted values back");
            (*storage).mass_kg = 0.031;
            assert_eq!(nmpc_set_params(storage), status::OK);
            let mut got = Params::DEFAULT;
            nmpc_get_params(&mut got);
            assert_eq!(got.mass_kg, 0.031);
            assert_eq!(nmpc_set_params(core::ptr::null()), status::ERR_ARGS);
            nmpc_get_params(core::ptr::null_mut());
        }
        assert!((GLUE.hover_thrust_n() - 0.031 * 9.81).abs() < 1e-6);
        assert_eq!(nmpc_task_step(), status::OK);
    }
}
