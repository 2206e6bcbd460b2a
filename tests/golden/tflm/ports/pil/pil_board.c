/*
 * pil_board.c - UART0, clock, tick and interrupt helpers of the PIL port
 * (see pil_board.h).
 */
#include "pil_board.h"

#define PIL_REG(addr) (*(volatile uint32_t *)(addr))

#define PIL_UART0_DATA PIL_REG(0x40004000u)
#define PIL_UART0_STATE PIL_REG(0x40004004u)
#define PIL_UART0_CTRL PIL_REG(0x40004008u)
#define PIL_UART0_INT PIL_REG(0x4000400Cu)
#define PIL_UART0_BAUDDIV PIL_REG(0x40004010u)
#define PIL_UART_STATE_TXFULL 0x1u
#define PIL_UART_STATE_RXFULL 0x2u
#define PIL_UART_CTRL_TX_EN 0x1u
#define PIL_UART_CTRL_RX_EN 0x2u
#define PIL_UART_CTRL_TX_INTEN 0x4u
#define PIL_UART_CTRL_RX_INTEN 0x8u
#define PIL_UART_INT_TX 0x1u
#define PIL_UART_INT_RX 0x2u
#define PIL_UART_BAUDDIV 217u /* 25 MHz / 115200 Bd (qemu ignores the rate) */

#define PIL_TIMER0_CTRL PIL_REG(0x40000000u)
#define PIL_TIMER0_VALUE PIL_REG(0x40000004u)
#define PIL_TIMER0_RELOAD PIL_REG(0x40000008u)
#define PIL_TIMER1_CTRL PIL_REG(0x40001000u)
#define PIL_TIMER1_VALUE PIL_REG(0x40001004u)
#define PIL_TIMER1_RELOAD PIL_REG(0x40001008u)
#define PIL_TIMER1_INT PIL_REG(0x4000100Cu)
#define PIL_TIMER_CTRL_ENABLE 0x1u
#define PIL_TIMER_CTRL_IRQ 0x8u

#define PIL_NVIC_ISER0 PIL_REG(0xE000E100u)
#define PIL_IRQ_UART0RX 0u
#define PIL_IRQ_UART0TX 1u
#define PIL_IRQ_TIMER1 9u

/* Linker script symbols (addresses only). */
extern uint32_t _estack[];
extern uint32_t BM_STACK_SIZE[];

static struct {
    uint32_t last_ticks; /* TIMER0 ticks elapsed at the last reading */
    uint32_t rest;       /* ticks not yet counted as a whole microsecond */
    uint32_t us;         /* the clock */
} pil_clock;

static volatile bool pil_tick;

static struct {
    char bytes[PIL_UART_TX_SIZE];
    volatile uint32_t head; /* next byte to send (main loop) */
    volatile uint32_t tail; /* next free byte (producer) */
} pil_tx;

uint32_t pil_irq_save(void)
{
    uint32_t primask;
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask) : : "memory");
    return primask;
}

void pil_irq_restore(uint32_t primask)
{
    __asm__ volatile("msr primask, %0" : : "r"(primask) : "memory");
}

void pil_sleep_unless(bool busy)
{
    if (!busy) {
        __asm__ volatile("dsb\n\twfi" : : : "memory");
    }
    __asm__ volatile("cpsie i\n\tisb" : : : "memory");
}

/* Paint from the bottom of the stack to just below the caller's frame. */
static void pil_paint_stack(void)
{
    uint32_t *word = (uint32_t *)((uintptr_t)_estack - (uintptr_t)BM_STACK_SIZE);
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    while (word < sp - 16) {
        *word = PIL_STACK_PAINT;
        ++word;
        __asm__ volatile("" : : : "memory");
    }
}

void pil_board_init(uint32_t period_us)
{
    (void)pil_irq_save();
    pil_paint_stack();
    PIL_TIMER0_CTRL = 0u;
    PIL_TIMER0_RELOAD = 0xFFFFFFFFu;
    PIL_TIMER0_VALUE = 0xFFFFFFFFu;
    PIL_TIMER0_CTRL = PIL_TIMER_CTRL_ENABLE;
    pil_clock.last_ticks = 0u;
    pil_clock.rest = 0u;
    pil_clock.us = 0u;
    if (period_us > 0u) {
        PIL_TIMER1_CTRL = 0u;
        PIL_TIMER1_RELOAD = period_us * PIL_TICKS_PER_US - 1u;
        PIL_TIMER1_VALUE = period_us * PIL_TICKS_PER_US - 1u;
        PIL_TIMER1_INT = 1u;
        PIL_TIMER1_CTRL = PIL_TIMER_CTRL_ENABLE | PIL_TIMER_CTRL_IRQ;
        PIL_NVIC_ISER0 = 1u << PIL_IRQ_TIMER1;
    }
    pil_tx.head = 0u;
    pil_tx.tail = 0u;
    PIL_UART0_BAUDDIV = PIL_UART_BAUDDIV;
    PIL_UART0_CTRL = PIL_UART_CTRL_TX_EN | PIL_UART_CTRL_RX_EN | PIL_UART_CTRL_RX_INTEN;
    (void)PIL_UART0_DATA; /* releases bytes that came before receive was enabled */
    PIL_NVIC_ISER0 = (1u << PIL_IRQ_UART0RX) | (1u << PIL_IRQ_UART0TX);
    pil_irq_restore(0u);
}

uint32_t pil_clock_us(void)
{
    const uint32_t primask = pil_irq_save();
    const uint32_t ticks = 0xFFFFFFFFu - PIL_TIMER0_VALUE;
    uint32_t us;
    pil_clock.rest += ticks - pil_clock.last_ticks;
    pil_clock.last_ticks = ticks;
    pil_clock.us += pil_clock.rest / PIL_TICKS_PER_US;
    pil_clock.rest %= PIL_TICKS_PER_US;
    us = pil_clock.us;
    pil_irq_restore(primask);
    return us;
}

bool pil_take_tick(void)
{
    const uint32_t primask = pil_irq_save();
    const bool tick = pil_tick;
    pil_tick = false;
    pil_irq_restore(primask);
    return tick;
}

bool pil_tick_pending(void)
{
    return pil_tick;
}

void TIMER1_IRQHandler(void)
{
    PIL_TIMER1_INT = 1u;
    pil_tick = true;
}

void UART0RX_IRQHandler(void)
{
    while ((PIL_UART0_STATE & PIL_UART_STATE_RXFULL) != 0u) {
        PIL_UART0_INT = PIL_UART_INT_RX; /* before the read: see pil_board.h */
        pil_on_byte((uint8_t)PIL_UART0_DATA);
    }
}

void UART0TX_IRQHandler(void)
{
    PIL_UART0_INT = PIL_UART_INT_TX;
    PIL_UART0_CTRL &= ~PIL_UART_CTRL_TX_INTEN; /* it only woke the main loop */
}

bool pil_uart_write(const char *bytes, uint32_t len)
{
    uint32_t used = pil_tx.tail - pil_tx.head;
    uint32_t i;
    if (len > PIL_UART_TX_SIZE - used) {
        return false;
    }
    for (i = 0u; i < len; ++i) {
        pil_tx.bytes[(pil_tx.tail + i) % PIL_UART_TX_SIZE] = bytes[i];
    }
    pil_tx.tail += len;
    return true;
}

void pil_uart_flush(void)
{
    while (pil_tx.head != pil_tx.tail) {
        if ((PIL_UART0_STATE & PIL_UART_STATE_TXFULL) != 0u) {
            /* the host is not taking bytes: wake on the transmit interrupt */
            PIL_UART0_INT = PIL_UART_INT_TX;
            PIL_UART0_CTRL |= PIL_UART_CTRL_TX_INTEN;
            return;
        }
        PIL_UART0_DATA = (uint8_t)pil_tx.bytes[pil_tx.head % PIL_UART_TX_SIZE];
        ++pil_tx.head;
    }
}

bool pil_uart_pending(void)
{
    return pil_tx.head != pil_tx.tail;
}
