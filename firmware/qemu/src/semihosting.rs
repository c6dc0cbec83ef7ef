//! The two semihosting calls the programs need, written out: `SYS_WRITE0` (print a
//! NUL-terminated string on the host's stdout) and `SYS_EXIT` (stop QEMU with a status).
//!
//! ARM: `bkpt 0xab` with the operation in r0 and its argument in r1. RISC-V: the
//! `slli x0, x0, 0x1f; ebreak; srai x0, x0, 7` sequence, uncompressed and within one 16-byte
//! aligned block, with the operation in a0 and its argument in a1. Both need QEMU's
//! `-semihosting-config enable=on,target=native`.

const SYS_WRITE0: usize = 0x04;
const SYS_EXIT: usize = 0x18;
/// `ADP_Stopped_ApplicationExit`: QEMU exits with status 0.
const EXIT_SUCCESS: usize = 0x20026;
/// `ADP_Stopped_RunTimeErrorUnknown`: QEMU exits with status 1.
const EXIT_FAILURE: usize = 0x20023;

#[cfg(target_arch = "arm")]
#[inline(always)]
fn call(op: usize, arg: usize) -> usize {
    let r;
    // SAFETY: the semihosting trap reads r0/r1 and the memory r1 points to (a valid,
    // NUL-terminated buffer or nothing), and writes r0.
    unsafe {
        core::arch::asm!("bkpt #0xab", inout("r0") op => r, in("r1") arg, options(nostack));
    }
    r
}

#[cfg(target_arch = "riscv32")]
#[inline(always)]
fn call(op: usize, arg: usize) -> usize {
    let r;
    // SAFETY: as above; the three instructions are the semihosting marker sequence and must stay
    // uncompressed and in one aligned block, which the directives guarantee.
    unsafe {
        core::arch::asm!(
            ".option push",
            ".option norvc",
            ".balign 16",
            "slli x0, x0, 0x1f",
            "ebreak",
            "srai x0, x0, 7",
            ".option pop",
            inout("a0") op => r,
            in("a1") arg,
            options(nostack),
        );
    }
    r
}

/// Prints `bytes` (any length; split into NUL-terminated chunks).
pub fn write_bytes(bytes: &[u8]) {
    let mut buf = [0u8; 128];
    for chunk in bytes.chunks(buf.len() - 1) {
        buf[..chunk.len()].copy_from_slice(chunk);
        buf[chunk.len()] = 0;
        call(SYS_WRITE0, buf.as_ptr() as usize);
    }
}

/// Prints a string.
pub fn write_str(s: &str) {
    write_bytes(s.as_bytes());
}

/// Stops the emulator: status 0 for `success`, 1 otherwise.
pub fn exit(success: bool) -> ! {
    call(SYS_EXIT, if success { EXIT_SUCCESS } else { EXIT_FAILURE });
    loop {
        core::hint::spin_loop();
    }
}
