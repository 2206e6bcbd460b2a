/*
 * mps2_an386.ld - linker script of the bare-metal port for the ARM MPS2
 * board with the AN386 FPGA image (Cortex-M4F), as emulated by
 * qemu-system-arm -M mps2-an386 -cpu cortex-m4.
 *
 * Memory map used (AN386 / qemu hw/arm/mps2.c):
 *   CODE  0x00000000, 4 MiB  ZBT SSRAM1: vector table, code, read-only
 *                            data and the load image of .data
 *   SRAM  0x20000000, 4 MiB  ZBT SSRAM2&3: .data, .bss, stack
 * The main stack grows down from the top of SRAM; BM_STACK_SIZE bytes are
 * reserved for it and the link fails if .data + .bss leave less room.
 * There is no heap. bm_startup.c copies .data and zeroes .bss.
 */
ENTRY(Reset_Handler)

BM_STACK_SIZE = 0x10000;

MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    SRAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}

SECTIONS
{
    .text :
    {
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > CODE

    .ARM.exidx :
    {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > CODE

    .data :
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > SRAM AT > CODE
    _sidata = LOADADDR(.data);

    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.*)
        *(COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > SRAM

    _estack = ORIGIN(SRAM) + LENGTH(SRAM);
    ASSERT(_ebss + BM_STACK_SIZE <= _estack, "mps2_an386.ld: .data + .bss leave no room for the stack")
}
