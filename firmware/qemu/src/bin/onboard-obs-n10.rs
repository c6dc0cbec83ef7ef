//! The constrained onboard NMPC, N = 10, six rows per stage (4 obstacles, the floor, the tilt limit), flying the pillar scenario on an emulated
//! microcontroller (see `nanompc_qemu::obstacles`).

#![no_std]
#![no_main]

use core::mem::MaybeUninit;
use nanompc_qemu::obstacles::{self, ObsController};

const R: usize = 6;
const LEN: usize = ObsController::<R>::buffer_len(10);

/// The controller's own storage.
#[unsafe(no_mangle)]
static mut NMPC_OBS_CTRL: MaybeUninit<ObsController<R>> = MaybeUninit::uninit();

/// The controller's buffer: all of the solver's memory, fixed at link time.
#[unsafe(no_mangle)]
static mut NMPC_BUF: [f32; LEN] = [0.0; LEN];

#[unsafe(no_mangle)]
extern "C" fn rust_main() -> ! {
    // SAFETY: the statics are used by nothing else; rust_main runs once, from the reset handler.
    unsafe {
        obstacles::program::<R>(
            &raw mut NMPC_OBS_CTRL,
            (&raw mut NMPC_BUF) as *mut f32,
            LEN,
            &obstacles::RUNS_SIX,
        )
    }
}
