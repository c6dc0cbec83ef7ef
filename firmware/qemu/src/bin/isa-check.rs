//! Checks that the emulated core has the instruction set its figures are reported for (see
//! `nanompc_qemu::isa`): on RV32, no F and no D, proven by an F instruction that traps.

#![no_std]
#![no_main]

#[unsafe(no_mangle)]
extern "C" fn rust_main() -> ! {
    nanompc_qemu::isa::program()
}
