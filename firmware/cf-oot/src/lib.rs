//! # nanompc-cf: the NMPC as a Crazyflie out-of-tree controller
//!
//! A static library with a C ABI for crazyflie-firmware's out-of-tree controller slot
//! (`CONFIG_CONTROLLER_OOT=y`, `stabilizer.controller = 6`) and app layer (`CONFIG_APP_ENABLE=y`).
//! The header is `include/nanompc_cf.h`; the app, Kbuild fragment and the step-by-step guide are in
//! `app/` and `docs/firmware.md`.
//!
//! - `controllerOutOfTree` (stabilizer task, 1 kHz, 1.8 KB stack) stays tiny: it publishes the
//!   state estimate and the setpoint's reference, reads the newest NMPC solution and hands its
//!   `[T, w]` to the firmware's PID controller as body-rate setpoints (deg/s, legacy pitch sign,
//!   thrust on the 0..65535 scale); with no fresh solution it falls back (level with hover
//!   thrust, then motors off; see [`fallback`]).
//! - `nmpc_task_step` (the app task, at the NMPC's rate) runs one RTI step of the N = 10
//!   controller whose memory is `static` (`OnboardNmpc` over a fixed buffer).
//! - The two exchange data through non-blocking sequence locks ([`exchange`]).
//!
//! On the host the same code is built with `std` for its tests, and the firmware's functions it
//! calls (`controllerPid`, `controllerPidInit`, `assertFail`) are replaced by recording stubs,
//! or, for the firmware-in-the-loop plant, by a host build of the firmware's own
//! ([`ffi::firmware::set_host_pid`]).

#![cfg_attr(target_os = "none", no_std)]
#![warn(missing_docs)]

pub mod convert;
pub mod exchange;
pub mod fallback;
pub mod glue;
pub mod horizon;
pub mod log_vars;
pub mod obstacles;
pub mod params;
pub mod trajmem;
pub mod types;

pub mod ffi;

pub use glue::{Glue, Stats, Task, status};

/// The horizon of the flashed controller.
pub const HORIZON: usize = 10;
/// The flashed controller's path-constraint rows. `NoConstraints`: the obstacles of the
/// parameter group `nmpcObs` are checked, published and logged, and there are no rows for them.
/// `nanompc_onboard::OnboardConstraints<R>` (R = 1 to 6): the app task gives them to the rows at
/// every step (the nearest `min(R, 4)`); docs/onboard.md has what each costs against the
/// controller's budget (R = 6: 22.6 KB of static RAM against 16 KB).
pub type Rows = nanompc_ocp::NoConstraints;
/// `f32`s of the controller's static buffer.
pub const BUFFER_LEN: usize =
    nanompc_onboard::OnboardNmpc::<&'static mut [f32], Rows>::buffer_len(HORIZON);
/// The NMPC's default period in ms (`NMPC_PERIOD_MS`; see docs/firmware.md for the budget).
pub const PERIOD_MS: u32 = 20;

/// The controller configuration flashed: the reference problem's weights, horizon 1 s with
/// N = 10, RK4 x 3, the Crazyflie 2.1's 27 g and the firmware's thrust cap of 4 x 0.12 N.
pub const CONFIG: nanompc_onboard::OnboardConfig =
    nanompc_onboard::OnboardConfig::crazyflie(HORIZON);
