//! Picks the linker script of the target: link-arm.ld (STM32F405 as QEMU's netduinoplus2 maps
//! it: flash at 0x0800_0000, 128 KB RAM at 0x2000_0000) or link-riscv.ld (QEMU virt: RAM at
//! 0x8000_0000, 512 KB used, the size of GAP8's L2).
fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default();
    println!("cargo:rustc-link-search={dir}");
    println!("cargo:rerun-if-changed=link-arm.ld");
    println!("cargo:rerun-if-changed=link-riscv.ld");
    match std::env::var("CARGO_CFG_TARGET_ARCH").as_deref() {
        Ok("arm") => println!("cargo:rustc-link-arg-bins=-Tlink-arm.ld"),
        Ok("riscv32") => println!("cargo:rustc-link-arg-bins=-Tlink-riscv.ld"),
        _ => {}
    }
}
