/*
 * bm_startup.c - reset handler and vector table for the bare-metal port.
 *
 * Target: qemu-system-arm -M mps2-an386 -cpu cortex-m4 (ARM MPS2 with the
 * AN386 FPGA image: Cortex-M4F, code in ZBT SSRAM1 at 0x00000000, data in
 * ZBT SSRAM2&3 at 0x20000000, see mps2_an386.ld). Also fits a real
 * Cortex-M4F whose memory map matches the linker script.
 *
 * Reset sequence (Reset_Handler):
 *   1. enable the FPU: CPACR (0xE000ED88) CP10 and CP11 = full access,
 *      then DSB and ISB, before any floating-point instruction executes;
 *   2. copy .data from its load address in code memory to SRAM;
 *   3. zero .bss;
 *   4. call main();
 *   5. leave through semihosting SYS_EXIT_EXTENDED with main's return value.
 * The vector table holds the 16 system exceptions and the 32 device
 * interrupts of the AN386 (IRQ 0..31). The device handlers used by the PIL
 * port (UART0RX_IRQHandler IRQ 0, UART0TX_IRQHandler IRQ 1,
 * TIMER0_IRQHandler IRQ 8, TIMER1_IRQHandler IRQ 9) are weak aliases of
 * bm_unhandled_irq: an image defines the ones it enables; every other
 * entry is bm_default_handler. Both stop the image as a fault.
 * Faults print their name on the host's standard error and exit with
 * status BM_FAULT_EXIT_STATUS, so a crashed image never hangs the emulator.
 *
 * The runtime uses no libc. GCC may emit calls to memcpy/memset/memmove
 * (struct copies, zero-initialised arrays) even with -nostdlib, so minimal
 * versions are defined here; their loops carry a compiler barrier so that
 * GCC cannot turn them back into calls to themselves.
 *
 * Link with: -nostdlib -nostartfiles -T mps2_an386.ld (plus -lgcc if the
 * code needs compiler helper routines).
 */
#include <stddef.h>
#include <stdint.h>

#include "bm_semihost.h"

/* Exit status reported when a fault handler runs. */
#define BM_FAULT_EXIT_STATUS 70

/* System Control Block registers. */
#define BM_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define BM_CPACR_CP10_CP11_FULL (0xFu << 20)

/* Symbols of the linker script (addresses only; never read as values). */
extern uint32_t _sidata[]; /* load address of .data (in code memory) */
extern uint32_t _sdata[];  /* start of .data in SRAM */
extern uint32_t _edata[];  /* end of .data in SRAM */
extern uint32_t _sbss[];   /* start of .bss */
extern uint32_t _ebss[];   /* end of .bss */
extern uint32_t _estack[]; /* initial main stack pointer (top of SRAM) */

int main(void);
void Reset_Handler(void) __attribute__((noreturn));
void bm_default_handler(void) __attribute__((noreturn));
void bm_unhandled_irq(void);
void NMI_Handler(void) __attribute__((noreturn));
void HardFault_Handler(void) __attribute__((noreturn));
void MemManage_Handler(void) __attribute__((noreturn));
void BusFault_Handler(void) __attribute__((noreturn));
void UsageFault_Handler(void) __attribute__((noreturn));
void UART0RX_IRQHandler(void) __attribute__((weak, alias("bm_unhandled_irq")));
void UART0TX_IRQHandler(void) __attribute__((weak, alias("bm_unhandled_irq")));
void TIMER0_IRQHandler(void) __attribute__((weak, alias("bm_unhandled_irq")));
void TIMER1_IRQHandler(void) __attribute__((weak, alias("bm_unhandled_irq")));
void *memcpy(void *dst, const void *src, size_t n);
void *memmove(void *dst, const void *src, size_t n);
void *memset(void *dst, int value, size_t n);

typedef void (*bm_handler_t)(void);

/* One vector table entry: the initial stack pointer or a handler. */
typedef union {
    const void *stack;
    bm_handler_t handler;
} bm_vector_t;

/* System exceptions 0..15, then device interrupts IRQ 0..31 (AN386). */
#define BM_VECTORS (16 + 32)

__attribute__((section(".vectors"), used)) const bm_vector_t bm_vector_table[BM_VECTORS] = {
    {.stack = _estack},
    {.handler = Reset_Handler},
    {.handler = NMI_Handler},
    {.handler = HardFault_Handler},
    {.handler = MemManage_Handler},
    {.handler = BusFault_Handler},
    {.handler = UsageFault_Handler},
    {.handler = 0},
    {.handler = 0},
    {.handler = 0},
    {.handler = 0},
    {.handler = bm_default_handler}, /* SVCall */
    {.handler = bm_default_handler}, /* DebugMonitor */
    {.handler = 0},
    {.handler = bm_default_handler}, /* PendSV */
    {.handler = bm_default_handler}, /* SysTick */
    {.handler = UART0RX_IRQHandler}, /* IRQ 0 */
    {.handler = UART0TX_IRQHandler}, /* IRQ 1 */
    {.handler = bm_default_handler}, /* IRQ 2 */
    {.handler = bm_default_handler}, /* IRQ 3 */
    {.handler = bm_default_handler}, /* IRQ 4 */
    {.handler = bm_default_handler}, /* IRQ 5 */
    {.handler = bm_default_handler}, /* IRQ 6 */
    {.handler = bm_default_handler}, /* IRQ 7 */
    {.handler = TIMER0_IRQHandler}, /* IRQ 8 */
    {.handler = TIMER1_IRQHandler}, /* IRQ 9 */
    {.handler = bm_default_handler}, /* IRQ 10 */
    {.handler = bm_default_handler}, /* IRQ 11 */
    {.handler = bm_default_handler}, /* IRQ 12 */
    {.handler = bm_default_handler}, /* IRQ 13 */
    {.handler = bm_default_handler}, /* IRQ 14 */
    {.handler = bm_default_handler}, /* IRQ 15 */
    {.handler = bm_default_handler}, /* IRQ 16 */
    {.handler = bm_default_handler}, /* IRQ 17 */
    {.handler = bm_default_handler}, /* IRQ 18 */
    {.handler = bm_default_handler}, /* IRQ 19 */
    {.handler = bm_default_handler}, /* IRQ 20 */
    {.handler = bm_default_handler}, /* IRQ 21 */
    {.handler = bm_default_handler}, /* IRQ 22 */
    {.handler = bm_default_handler}, /* IRQ 23 */
    {.handler = bm_default_handler}, /* IRQ 24 */
    {.handler = bm_default_handler}, /* IRQ 25 */
    {.handler = bm_default_handler}, /* IRQ 26 */
    {.handler = bm_default_handler}, /* IRQ 27 */
    {.handler = bm_default_handler}, /* IRQ 28 */
    {.handler = bm_default_handler}, /* IRQ 29 */
    {.handler = bm_default_handler}, /* IRQ 30 */
    {.handler = bm_default_handler}, /* IRQ 31 */
};

static void bm_fault(const char *name) __attribute__((noreturn));

static void bm_fault(const char *name)
{
    bm_eputs("\nbm: fault: ");
    bm_eputs(name);
    bm_eputs("\n");
    bm_exit(BM_FAULT_EXIT_STATUS);
}

void bm_default_handler(void)
{
    bm_fault("unexpected exception");
}

void bm_unhandled_irq(void)
{
    bm_fault("unexpected interrupt");
}

void NMI_Handler(void)
{
    bm_fault("NMI");
}

void HardFault_Handler(void)
{
    bm_fault("HardFault");
}

void MemManage_Handler(void)
{
    bm_fault("MemManage");
}

void BusFault_Handler(void)
{
    bm_fault("BusFault");
}

void UsageFault_Handler(void)
{
    bm_fault("UsageFault");
}

void *memcpy(void *dst, const void *src, size_t n)
{
    unsigned char *d = (unsigned char *)dst;
    const unsigned char *s = (const unsigned char *)src;
    size_t i;
    for (i = 0u; i < n; ++i) {
        d[i] = s[i];
        __asm__ volatile("" ::: "memory");
    }
    return dst;
}

void *memmove(void *dst, const void *src, size_t n)
{
    unsigned char *d = (unsigned char *)dst;
    const unsigned char *s = (const unsigned char *)src;
    size_t i;
    if ((uintptr_t)d <= (uintptr_t)s) {
        for (i = 0u; i < n; ++i) {
            d[i] = s[i];
            __asm__ volatile("" ::: "memory");
        }
    } else {
        for (i = n; i > 0u; --i) {
            d[i - 1u] = s[i - 1u];
            __asm__ volatile("" ::: "memory");
        }
    }
    return dst;
}

void *memset(void *dst, int value, size_t n)
{
    unsigned char *d = (unsigned char *)dst;
    size_t i;
    for (i = 0u; i < n; ++i) {
        d[i] = (unsigned char)value;
        __asm__ volatile("" ::: "memory");
    }
    return dst;
}

static void bm_enable_fpu(void)
{
    BM_CPACR |= BM_CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
}

static void bm_init_memory(void)
{
    uint32_t *src = _sidata;
    uint32_t *dst = _sdata;
    while (dst < _edata) {
        *dst = *src;
        ++dst;
        ++src;
        __asm__ volatile("" ::: "memory");
    }
    for (dst = _sbss; dst < _ebss; ++dst) {
        *dst = 0u;
        __asm__ volatile("" ::: "memory");
    }
}

void Reset_Handler(void)
{
    bm_enable_fpu();
    bm_init_memory();
    bm_exit((int32_t)main());
}
