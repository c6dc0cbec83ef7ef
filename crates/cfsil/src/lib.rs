//! # nanompc-cfsil: the Crazyflie firmware's own code in the loop
//!
//! The user brings a crazyflie-firmware checkout (`--cf-firmware DIR`, `CRAZYFLIE_FIRMWARE`, or
//! a config key; [`tree::FirmwareTree::locate`]). nanompc compiles the firmware's controllers,
//! PID, filters, power distribution, planner and Kalman core for the host together with its own
//! entry points (`c/nanompc_sil.c`), with the system C compiler, into a shared library in a cache
//! folder ([`build`]), loads it ([`Firmware::load`]) and calls it through the firmware's own
//! structs, which cross the interface with the Crazyflie's layout (`nanompc_cf::types`).
//! Nothing of the firmware is part of nanompc.
//!
//! What the library gives:
//! - [`Lpf2p`]: the 2nd-order low-pass of `filter.c` (the gyro's, at 1 kHz and 80 Hz);
//! - [`Firmware::controller_init`] / [`Firmware::controller`]: the PID, Mellinger, Brescianini
//!   and Lee controllers, one instance each per loaded library;
//! - [`Firmware::power_distribution`] and [`Firmware::power_cap`]: `control_t` to motor
//!   commands;
//! - [`Firmware::constants`]: the platform's thrust limits, motor curve and loop rates as the
//!   checkout defines them.
//!
//! [`traces`] records the golden traces that the simulator's tests check its models against.

pub mod app;
pub mod build;
pub mod flight;
pub mod hlc;
pub mod log_port;
pub mod script;
pub mod stabilizer;
pub mod traces;
pub mod tree;

use nanompc_cf::types::{Axis3f, Control, SensorData, Setpoint, State};
use std::path::{Path, PathBuf};
pub use tree::FirmwareTree;

/// What can go wrong between a checkout and a loaded library.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// No checkout was named.
    NoCheckout,
    /// The folder is not a crazyflie-firmware checkout.
    NotACheckout {
        /// The folder.
        dir: PathBuf,
        /// A file it lacks.
        missing: String,
        /// Where the folder came from.
        from: String,
    },
    /// `make cf2_defconfig` has not been run in it.
    NotConfigured {
        /// The folder.
        dir: PathBuf,
    },
    /// The C compiler could not be started.
    Compiler {
        /// The command.
        command: String,
        /// The system's message.
        err: String,
    },
    /// The firmware's sources did not compile.
    CompileFailed {
        /// The checkout.
        dir: PathBuf,
        /// The whole command.
        command: String,
        /// The compiler's error lines.
        errors: String,
    },
    /// The built library could not be loaded.
    Load {
        /// The library.
        path: PathBuf,
        /// The loader's message.
        err: String,
    },
    /// The library's structs or interface version are not the ones nanompc mirrors.
    Interface {
        /// What differs.
        what: String,
    },
    /// A file could not be written.
    Io {
        /// The file.
        path: PathBuf,
        /// The system's message.
        err: String,
    },
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::NoCheckout => write!(
                f,
                "the firmware-in-the-loop mode needs a crazyflie-firmware checkout: {}",
                tree::HOW_TO_GET
            ),
            Error::NotACheckout { dir, missing, from } => write!(
                f,
                "{} (from {from}) is not a crazyflie-firmware checkout: it has no {missing}; {}",
                dir.display(),
                tree::HOW_TO_GET
            ),
            Error::NotConfigured { dir } => write!(
                f,
                "{} has no {}: run `make cf2_defconfig` in it first",
                dir.display(),
                tree::AUTOCONF
            ),
            Error::Compiler { command, err } => write!(
                f,
                "cannot run the C compiler `{command}` ({err}): install gcc (apt-get install gcc) or set CC"
            ),
            Error::CompileFailed {
                dir,
                command,
                errors,
            } => write!(
                f,
                "compiling the firmware at {} for the host failed:\n{errors}\ncommand: {command}",
                dir.display()
            ),
            Error::Load { path, err } => write!(f, "cannot load {}: {err}", path.display()),
            Error::Interface { what } => write!(f, "firmware interface mismatch: {what}"),
            Error::Io { path, err } => write!(f, "{}: {err}", path.display()),
        }
    }
}

impl std::error::Error for Error {}

/// The version of `c/nanompc_sil.c`'s interface this crate speaks.
const API_VERSION: u32 = 1;

/// The platform's constants as the checkout defines them (`platform_defaults*.h`,
/// `stabilizer_types.h`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constants {
    /// `THRUST_MIN`: below it a motor is cut off (N per motor).
    pub thrust_min_n: f64,
    /// `THRUST_MAX`: full scale of the command (N per motor).
    pub thrust_max_n: f64,
    /// `THRUST2TORQUE` (m).
    pub thrust_to_torque_m: f64,
    /// `ARM_LENGTH` (m).
    pub arm_length_m: f64,
    /// `CF_MASS` (kg).
    pub mass_kg: f64,
    /// `VMOTOR2THRUST0..3`: thrust (N) as a cubic of the motor voltage (V).
    pub vmotor_to_thrust: [f64; 4],
    /// `RATE_MAIN_LOOP` (Hz).
    pub main_loop_hz: f64,
    /// `ATTITUDE_RATE` (Hz).
    pub attitude_hz: f64,
    /// `POSITION_RATE` (Hz).
    pub position_hz: f64,
}

/// The firmware's controllers that compile for the host (`ControllerType` numbers).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    /// `controller_pid.c`: cascaded PID.
    Pid = 1,
    /// `controller_mellinger.c`.
    Mellinger = 2,
    /// `controller_brescianini.c`.
    Brescianini = 4,
    /// `controller_lee.c`.
    Lee = 5,
}

impl ControllerKind {
    /// All of them.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::Pid,
        ControllerKind::Mellinger,
        ControllerKind::Brescianini,
        ControllerKind::Lee,
    ];

    /// The firmware's name.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pid => "pid",
            ControllerKind::Mellinger => "mellinger",
            ControllerKind::Brescianini => "brescianini",
            ControllerKind::Lee => "lee",
        }
    }
}

type FnSize = unsafe extern "C" fn() -> usize;

/// The library's entry points.
#[derive(Clone, Copy)]
struct Api {
    assert_count: unsafe extern "C" fn(*mut *const std::ffi::c_char) -> u32,
    lpf2p_size: FnSize,
    lpf2p_init: unsafe extern "C" fn(*mut u8, f32, f32),
    lpf2p_apply: unsafe extern "C" fn(*mut u8, f32) -> f32,
    controller_init: unsafe extern "C" fn(i32) -> i32,
    controller: unsafe extern "C" fn(
        i32,
        *mut Control,
        *const Setpoint,
        *const SensorData,
        *const State,
        u32,
    ) -> i32,
    power_distribution: unsafe extern "C" fn(*const Control, *mut i32),
    power_cap: unsafe extern "C" fn(*const i32, *mut u16) -> i32,
    kalman_init: unsafe extern "C" fn(*const f32, f32, u32),
    kalman_imu: unsafe extern "C" fn(*const Axis3f, *const Axis3f),
    #[allow(clippy::type_complexity)]
    kalman_step:
        unsafe extern "C" fn(u32, i32, *const f32, f32, f32, f32, *const f32, f32, f32, *mut State),
    kalman_resets: unsafe extern "C" fn() -> u32,
    pid_controller_init: unsafe extern "C" fn(),
    pid_controller:
        unsafe extern "C" fn(*mut Control, *const Setpoint, *const SensorData, *const State, u32),
}

/// A checkout's firmware code, compiled and loaded.
pub struct Firmware {
    api: Api,
    /// The out-of-tree app's part ([`app`]).
    app: app::AppApi,
    /// The high-level commander ([`hlc`]).
    hlc: hlc::HlcApi,
    constants: Constants,
    tree: FirmwareTree,
    path: PathBuf,
    // Last, so that it is dropped after everything that holds its function pointers.
    _lib: libloading::Library,
}

impl std::fmt::Debug for Firmware {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Firmware")
            .field("tree", &self.tree)
            .field("path", &self.path)
            .field("constants", &self.constants)
            .finish()
    }
}

impl Firmware {
    /// Builds (or takes from the cache) and loads the library of `tree`. Loading the same
    /// library twice in one process gives the same instance (the firmware's statics are shared):
    /// use [`Firmware::load_instance`] for independent vehicles.
    pub fn load(tree: &FirmwareTree) -> Result<Self, Error> {
        let path = build::library(tree)?;
        Self::load_library(tree, &path)
    }

    /// A library of `tree` with statics of its own: the built library is copied to a file of
    /// its own, loaded, and the copy removed (the loaded mapping stays). Vehicles flown at once
    /// in one process (the threads of a sweep) each need one.
    pub fn load_instance(tree: &FirmwareTree) -> Result<Self, Error> {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let path = build::library(tree)?;
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let copy = path.with_file_name(format!("instance-{}-{n}.so", std::process::id()));
        std::fs::copy(&path, &copy).map_err(|e| Error::Io {
            path: copy.clone(),
            err: e.to_string(),
        })?;
        let fw = Self::load_library(tree, &copy);
        let _ = std::fs::remove_file(&copy);
        fw
    }

    /// Loads an already built library.
    pub fn load_library(tree: &FirmwareTree, path: &Path) -> Result<Self, Error> {
        let load_err = |e: libloading::Error| Error::Load {
            path: path.to_path_buf(),
            err: e.to_string(),
        };
        // SAFETY: the library is nanompc's own build of the firmware's sources and its entry
        // points; loading it runs no constructors of its own.
        let lib = unsafe { libloading::Library::new(path) }.map_err(load_err)?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: each symbol is defined in c/nanompc_sil.c with exactly the signature
                // of the field it is stored in.
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }.map_err(load_err)?
            };
        }
        let version: unsafe extern "C" fn() -> u32 = sym!("nsil_api_version");
        // SAFETY: no arguments, returns a constant.
        let v = unsafe { version() };
        if v != API_VERSION {
            return Err(Error::Interface {
                what: format!(
                    "{} speaks version {v}, nanompc {API_VERSION}",
                    path.display()
                ),
            });
        }
        let layout: unsafe extern "C" fn(*mut u32) = sym!("nsil_layout");
        let mut l = [0u32; 8];
        // SAFETY: writes exactly 8 words.
        unsafe { layout(l.as_mut_ptr()) };
        let want = [
            size_of::<Setpoint>(),
            size_of::<State>(),
            size_of::<SensorData>(),
            size_of::<Control>(),
            core::mem::offset_of!(Control, control_mode),
            core::mem::offset_of!(Setpoint, mode),
            core::mem::offset_of!(State, velocity),
            core::mem::offset_of!(SensorData, interrupt_timestamp),
        ];
        for (i, (got, want)) in l.iter().zip(want).enumerate() {
            if *got as usize != want {
                return Err(Error::Interface {
                    what: format!("layout word {i}: the firmware has {got}, nanompc {want}"),
                });
            }
        }
        let consts: unsafe extern "C" fn(*mut f64) = sym!("nsil_constants");
        let mut c = [0f64; 12];
        // SAFETY: writes exactly 12 doubles.
        unsafe { consts(c.as_mut_ptr()) };
        let api = Api {
            assert_count: sym!("nsil_assert_count"),
            lpf2p_size: sym!("nsil_lpf2p_size"),
            lpf2p_init: sym!("nsil_lpf2p_init"),
            lpf2p_apply: sym!("nsil_lpf2p_apply"),
            controller_init: sym!("nsil_controller_init"),
            controller: sym!("nsil_controller"),
            power_distribution: sym!("nsil_power_distribution"),
            power_cap: sym!("nsil_power_cap"),
            kalman_init: sym!("nsil_kalman_init"),
            kalman_imu: sym!("nsil_kalman_imu"),
            kalman_step: sym!("nsil_kalman_step"),
            kalman_resets: sym!("nsil_kalman_resets"),
            pid_controller_init: sym!("controllerPidInit"),
            pid_controller: sym!("controllerPid"),
        };
        let app = app::AppApi::load(&lib, path)?;
        let hlc = hlc::HlcApi::load(&lib, path)?;
        Ok(Self {
            api,
            app,
            hlc,
            constants: Constants {
                thrust_min_n: c[0],
                thrust_max_n: c[1],
                thrust_to_torque_m: c[2],
                arm_length_m: c[3],
                mass_kg: c[4],
                vmotor_to_thrust: [c[5], c[6], c[7], c[8]],
                main_loop_hz: c[9],
                attitude_hz: c[10],
                position_hz: c[11],
            },
            tree: tree.clone(),
            path: path.to_path_buf(),
            _lib: lib,
        })
    }

    /// The checkout.
    pub fn tree(&self) -> &FirmwareTree {
        &self.tree
    }

    /// The loaded library's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The platform's constants.
    pub fn constants(&self) -> Constants {
        self.constants
    }

    /// How many firmware assertions have failed so far, and the file of the last one.
    pub fn assertions_failed(&self) -> (u32, String) {
        let mut p: *const std::ffi::c_char = std::ptr::null();
        // SAFETY: writes a pointer to a NUL-terminated static buffer of the library.
        let n = unsafe { (self.api.assert_count)(&mut p) };
        let s = if p.is_null() {
            String::new()
        } else {
            // SAFETY: the buffer is NUL-terminated (c/nanompc_sil.c) and lives as long as the
            // library.
            unsafe { std::ffi::CStr::from_ptr(p) }
                .to_string_lossy()
                .into_owned()
        };
        (n, s)
    }

    /// A new 2nd-order low-pass at `sample_hz` with cut-off `cutoff_hz`.
    pub fn lpf2p(&self, sample_hz: f32, cutoff_hz: f32) -> Lpf2p<'_> {
        // SAFETY: returns sizeof(lpf2pData).
        let n = unsafe { (self.api.lpf2p_size)() };
        let mut mem = vec![0u64; n.div_ceil(8)];
        // SAFETY: `mem` holds at least sizeof(lpf2pData) bytes, 8-byte aligned.
        unsafe { (self.api.lpf2p_init)(mem.as_mut_ptr().cast(), sample_hz, cutoff_hz) };
        Lpf2p { fw: self, mem }
    }

    /// Initialises a controller (its one instance in this library).
    pub fn controller_init(&mut self, kind: ControllerKind) {
        // SAFETY: a known controller number; the controllers' init functions take no input.
        unsafe { (self.api.controller_init)(kind as i32) };
    }

    /// One stabilizer tick of a controller, as `stabilizer.c` calls it.
    pub fn controller(
        &mut self,
        kind: ControllerKind,
        control: &mut Control,
        setpoint: &Setpoint,
        sensors: &SensorData,
        state: &State,
        tick: u32,
    ) {
        // SAFETY: every pointer is to a live struct of the firmware's layout (checked at load).
        unsafe { (self.api.controller)(kind as i32, control, setpoint, sensors, state, tick) };
    }

    /// `powerDistribution`: uncapped motor commands (0..65535 scale, may exceed it).
    pub fn power_distribution(&self, control: &Control) -> [i32; 4] {
        let mut m = [0i32; 4];
        // SAFETY: reads one control_t, writes 4 words.
        unsafe { (self.api.power_distribution)(control, m.as_mut_ptr()) };
        m
    }

    /// `powerDistributionCap`: the commands with the highest capped at 65535 (the excess taken
    /// from all four) and the idle thrust as the floor; and whether it capped.
    pub fn power_cap(&self, uncapped: &[i32; 4]) -> ([u16; 4], bool) {
        let mut pwm = [0u16; 4];
        // SAFETY: reads 4 words, writes 4 half-words.
        let c = unsafe { (self.api.power_cap)(uncapped.as_ptr(), pwm.as_mut_ptr()) };
        (pwm, c != 0)
    }
}

/// One tick's measurements for the Kalman estimator.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurements {
    /// Motion capture (external position), m, and its standard deviation.
    pub position: Option<([f32; 3], f32)>,
    /// Downward range (the Flow deck's ToF), m, and its standard deviation.
    pub tof: Option<(f32, f32)>,
    /// Optical flow: accumulated pixels x, y over `dt` s, and the standard deviation.
    pub flow: Option<([f32; 2], f32, f32)>,
}

impl Firmware {
    /// `kalmanCoreInit` at `pos` (m) and `yaw_rad`, with the default parameters.
    pub fn kalman_init(&mut self, pos: [f32; 3], yaw_rad: f32, now_ms: u32) {
        // SAFETY: reads 3 floats.
        unsafe { (self.api.kalman_init)(pos.as_ptr(), yaw_rad, now_ms) }
    }

    /// Queues one IMU sample (acc in g, gyro in deg/s, body frame).
    pub fn kalman_imu(&mut self, acc_g: [f32; 3], gyro_deg_s: [f32; 3]) {
        let a = Axis3f {
            x: acc_g[0],
            y: acc_g[1],
            z: acc_g[2],
        };
        let g = Axis3f {
            x: gyro_deg_s[0],
            y: gyro_deg_s[1],
            z: gyro_deg_s[2],
        };
        // SAFETY: reads two Axis3f.
        unsafe { (self.api.kalman_imu)(&a, &g) }
    }

    /// One estimator tick as `estimator_kalman.c` runs it (prediction at 100 Hz, process noise,
    /// the measurements, finalize, bounds, externalize): the state estimate.
    pub fn kalman_step(&mut self, now_ms: u32, flying: bool, m: &Measurements) -> State {
        let mut out = State::default();
        let pos = m.position.map(|p| p.0);
        let flow = m.flow.map(|f| f.0);
        // SAFETY: the optional pointers are to live arrays of 3 and 2 floats or null; writes one
        // state_t.
        unsafe {
            (self.api.kalman_step)(
                now_ms,
                i32::from(flying),
                pos.as_ref().map_or(std::ptr::null(), |p| p.as_ptr()),
                m.position.map_or(0.0, |p| p.1),
                m.tof.map_or(-1.0, |t| t.0),
                m.tof.map_or(0.0, |t| t.1),
                flow.as_ref().map_or(std::ptr::null(), |f| f.as_ptr()),
                m.flow.map_or(0.0, |f| f.1),
                m.flow.map_or(0.0, |f| f.2),
                &mut out,
            )
        };
        out
    }

    /// The firmware's own `controllerPidInit` and `controllerPid`, for the out-of-tree
    /// controller's calls (`nanompc_cf::ffi::firmware::set_host_pid`). They are valid while this
    /// library is loaded.
    pub fn host_pid(&self) -> nanompc_cf::ffi::firmware::HostPid {
        nanompc_cf::ffi::firmware::HostPid {
            init: self.api.pid_controller_init,
            pid: self.api.pid_controller,
        }
    }

    /// How often the estimate left the supervisor's bounds and was reset.
    pub fn kalman_resets(&self) -> u32 {
        // SAFETY: no arguments.
        unsafe { (self.api.kalman_resets)() }
    }
}

/// One `lpf2pData` of the firmware.
#[derive(Debug)]
pub struct Lpf2p<'a> {
    fw: &'a Firmware,
    mem: Vec<u64>,
}

impl Lpf2p<'_> {
    /// `lpf2pApply`.
    pub fn apply(&mut self, x: f32) -> f32 {
        // SAFETY: `mem` is an initialised lpf2pData.
        unsafe { (self.fw.api.lpf2p_apply)(self.mem.as_mut_ptr().cast(), x) }
    }
}

/// What the golden traces read besides a controller's outputs (the entry points of
/// `c/nanompc_sil.c` after `nsil_kalman_resets`), looked up when asked for.
impl Firmware {
    fn entry<T: Copy>(&self, name: &str) -> Result<T, Error> {
        let sym = format!("{name}\0");
        // SAFETY: the caller names an entry point of c/nanompc_sil.c and gives `T` its exact
        // signature.
        unsafe { self._lib.get::<T>(sym.as_bytes()) }
            .map(|s| *s)
            .map_err(|e| Error::Load {
                path: self.path.clone(),
                err: e.to_string(),
            })
    }

    /// `controllerPid`'s intermediate setpoints after its last call: the attitude setpoint of
    /// its position loop (roll, pitch, yaw in deg, the legacy frame: pitch inverted) and the
    /// rate setpoint of its attitude loop (deg/s, legacy frame).
    pub fn pid_setpoints(&self) -> Result<([f32; 3], [f32; 3]), Error> {
        let f: unsafe extern "C" fn(*mut f32) = self.entry("nsil_pid_setpoints")?;
        let mut o = [0f32; 6];
        // SAFETY: writes exactly 6 floats.
        unsafe { f(o.as_mut_ptr()) };
        Ok(([o[0], o[1], o[2]], [o[3], o[4], o[5]]))
    }

    /// `controllerMellinger`'s desired thrust axis (world frame), its thrust command (legacy
    /// units) and its `massThrust` (legacy units per N), after its last call.
    pub fn mellinger_setpoints(&self) -> Result<([f32; 3], f32, f32), Error> {
        let f: unsafe extern "C" fn(*mut f32) = self.entry("nsil_mellinger_setpoints")?;
        let mut o = [0f32; 5];
        // SAFETY: writes exactly 5 floats.
        unsafe { f(o.as_mut_ptr()) };
        Ok(([o[0], o[1], o[2]], o[3], o[4]))
    }

    /// The Kalman core's standard deviations (square roots of its covariance's diagonal): x, y,
    /// z (m), body velocity (m/s), attitude error (rad).
    pub fn kalman_std(&self) -> Result<[f32; 9], Error> {
        let f: unsafe extern "C" fn(*mut f32) = self.entry("nsil_kalman_std")?;
        let mut o = [0f32; 9];
        // SAFETY: writes exactly 9 floats.
        unsafe { f(o.as_mut_ptr()) };
        Ok(o)
    }
}
