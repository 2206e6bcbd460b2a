/*
 * pil_board.h - board support of the processor-in-the-loop port: the emulated
 * MPS2 AN386 (qemu-system-arm -M mps2-an386 -cpu cortex-m4).
 *
 * Peripherals used (AN386 / qemu hw/arm/mps2.c; all clocked by the 25 MHz SYSCLK):
 *   UART0   CMSDK APB UART at 0x40004000 (DATA +0x0, STATE +0x4, CTRL +0x8,
 *           INTSTATUS/INTCLEAR +0xC, BAUDDIV +0x10); receive interrupt IRQ 0,
 *           transmit interrupt IRQ 1. qemu puts it on the host chardev of
 *           `-serial`; it has no FIFO: one byte is held until DATA is read, and qemu
 *           holds further bytes back meanwhile (no overrun, no loss).
 *   TIMER0  CMSDK APB timer at 0x40000000, free running: the microsecond clock.
 *   TIMER1  CMSDK APB timer at 0x40001000, periodic interrupt (IRQ 9): the tick.
 * SysTick stays with the instruction counter (bm_counter.h).
 *
 * Quirks of qemu's UART model handled here: bytes that arrived before receive was
 * enabled stall until DATA is read once, so pil_board_init() reads it once after
 * enabling; the receive interrupt is cleared before DATA is read, else the next
 * byte's interrupt (raised during the read) is cleared with it and the byte waits.
 *
 * Call contexts: pil_board_init() once from main() before enabling interrupts;
 * pil_on_byte() (supplied by the application port) is called from the UART0 receive
 * interrupt; pil_uart_write() and pil_uart_flush() from the main loop only (or with
 * interrupts masked); pil_clock_us() and pil_irq_save()/pil_irq_restore() from any
 * context. No libc, no heap.
 */
#ifndef PIL_BOARD_H
#define PIL_BOARD_H

#include <stdbool.h>
#include <stdint.h>

/* SYSCLK ticks per microsecond (TIMER0/TIMER1 clock, 25 MHz). */
#define PIL_TICKS_PER_US 25u

/* Bytes of the transmit queue (a few lines of the longest, 139 bytes). */
#define PIL_UART_TX_SIZE 1024u

/* Supplied by the application port: one received byte (UART0 receive interrupt). */
void pil_on_byte(uint8_t byte);

/* Interrupt handlers (entries of the vector table in bm_startup.c). */
void UART0RX_IRQHandler(void);
void UART0TX_IRQHandler(void);
void TIMER1_IRQHandler(void);

/* Word painted over the unused stack by pil_board_init(): the lowest word that no
 * longer holds it marks the stack's high-water (read by the harness after a run). */
#define PIL_STACK_PAINT 0xC5C5C5C5u

/* Paint the unused stack, start the clock, the tick (period_us > 0; 0: no tick)
 * and UART0 with its receive interrupt; interrupts are enabled on return. */
void pil_board_init(uint32_t period_us);

/* Microseconds since pil_board_init(), free running (wraps after 71.6 min). Must be
 * called at least every 171 s (TIMER0 wraps then). */
uint32_t pil_clock_us(void);

/* Whether a tick came since the last call (clears it). */
bool pil_take_tick(void);

/* Whether a tick came since pil_take_tick() last cleared it (does not clear it). */
bool pil_tick_pending(void);

/* Queue `len` bytes for transmission, all or none; false when they do not fit. */
bool pil_uart_write(const char *bytes, uint32_t len);

/* Hand queued bytes to the UART as long as it takes them. */
void pil_uart_flush(void);

/* Whether bytes are still queued. */
bool pil_uart_pending(void);

/* Mask interrupts; returns the previous PRIMASK for pil_irq_restore(). */
uint32_t pil_irq_save(void);

/* Restore PRIMASK as pil_irq_save() found it. */
void pil_irq_restore(uint32_t primask);

/* Main loop, with interrupts masked by pil_irq_save(): unless `busy`, sleep until an
 * interrupt is pending (WFI); then unmask, so that the pending handlers run. */
void pil_sleep_unless(bool busy);

#endif /* PIL_BOARD_H */
