//! The onboard NMPC with horizon N = 20 on an emulated microcontroller (see the library docs).

#![no_std]
#![no_main]

use nanompc_qemu::Controller;

const N: usize = 20;
const LEN: usize = Controller::buffer_len(N);

/// The controller's buffer: all of the solver's memory, fixed at link time.
#[unsafe(no_mangle)]
static mut NMPC_BUF: [f32; LEN] = [0.0; LEN];

#[unsafe(no_mangle)]
extern "C" fn rust_main() -> ! {
    // SAFETY: NMPC_BUF is used by nothing else; rust_main runs once, from the reset handler.
    unsafe { nanompc_qemu::program(N, (&raw mut NMPC_BUF) as *mut f32, LEN) }
}
