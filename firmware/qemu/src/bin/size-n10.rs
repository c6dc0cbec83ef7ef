//! The N = 10 controller alone (flash and static RAM; see `nanompc_qemu::size_probe`).

#![no_std]
#![no_main]

use nanompc_qemu::Controller;

const N: usize = 10;
const LEN: usize = Controller::buffer_len(N);

/// The controller's buffer.
#[unsafe(no_mangle)]
static mut NMPC_BUF: [f32; LEN] = [0.0; LEN];

#[unsafe(no_mangle)]
extern "C" fn rust_main() -> ! {
    // SAFETY: NMPC_BUF is used by nothing else; rust_main runs once, from the reset handler.
    unsafe { nanompc_qemu::size_probe(N, (&raw mut NMPC_BUF) as *mut f32, LEN) }
}
