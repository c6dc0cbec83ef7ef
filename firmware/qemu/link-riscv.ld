/* QEMU's riscv32 virt machine: RAM at 0x8000_0000, where `-bios none` jumps. 512 KB are used, the
 * size of GAP8's L2; everything is loaded by QEMU's ELF loader, so .data needs no copy. */
MEMORY
{
  RAM (rwx) : ORIGIN = 0x80000000, LENGTH = 512K
}

ENTRY(_start)
_stack_top = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
  .text :
  {
    KEEP(*(.text.start));
    *(.text .text.*);
  } > RAM

  .rodata : ALIGN(4)
  {
    *(.srodata .srodata.*);
    *(.rodata .rodata.*);
    . = ALIGN(4);
  } > RAM

  .data : ALIGN(4)
  {
    *(.sdata .sdata.*);
    *(.data .data.*);
    . = ALIGN(4);
  } > RAM

  .bss (NOLOAD) : ALIGN(4)
  {
    _sbss = .;
    *(.sbss .sbss.*);
    *(.bss .bss.* COMMON);
    . = ALIGN(4);
    _ebss = .;
  } > RAM
}
