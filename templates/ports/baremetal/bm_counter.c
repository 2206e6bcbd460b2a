/*
 * bm_counter.c - exact instruction counter for the emulated Cortex-M4.
 *
 * See bm_counter.h for the method and its limits. The two sampling entry
 * points are naked functions whose instruction paths are fixed by hand, so
 * the position of every SysTick read relative to the entry (E) and exit (X)
 * of the routine is known:
 *
 *   E+0      push {r4-r7}
 *   E+1..4   r0 = &raw slot, r1 = &SYST_CVR        (movw/movt pairs)
 *   E+5      v0 = SYST_CVR
 *   E+6      polls left = BM_POLL_LIMIT
 *   loop:    poll i (i = 1..k) reads at t_i = E + 2 + 5*i, gives up when
 *            no poll is left (SysTick not running: sample marked invalid),
 *            exits at the first value != v0; the tick B1 lies in
 *            (t_(k-1), t_k], i.e. (t_k - 5, t_k]
 *   t_k+5    31 nops
 *   t_k+36   w0 = SYST_CVR     the next tick B2 = B1 + 40 lies in
 *   t_k+37   w1 = SYST_CVR     [t_k+36, t_k+40]; j = number of w0..w3
 *   t_k+38   w2 = SYST_CVR     still showing the old value, so
 *   t_k+39   w3 = SYST_CVR     B2 = t_k + 36 + j exactly
 *   t_k+40   w4 = SYST_CVR     (must show the new value)
 *   t_k+41   stmia (w4, polls left, old value, w0..w3) to the raw slot
 *   t_k+42   pop {r4-r7}
 *   t_k+43   bx lr (start) / b bm__counter_finish (read)
 *   X = t_k+44 for bm_counter_start
 *
 * With tick index n = 0xFFFFFF - w4 (SysTick counts down), B2 = 40*n + c
 * for a constant c of the run, hence t_k = 40*n - 36 - j + c, and
 *   count = E_read - X_start - 1      (the `bl bm_counter_read` excluded)
 * modulo BM_COUNTER_WRAP.
 *
 * Compiles warning-free under the strict arm flags of
 * tflm_codegen.firmware_sim.toolchain.toolchain (naked functions contain basic asm only). No libc.
 */
#include <stdbool.h>
#include <stdint.h>

#include "bm_counter.h"
#include "bm_semihost.h"

#define BM_SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define BM_SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define BM_SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define BM_SYST_CSR_ENABLE 0x1u
#define BM_SYST_CSR_CLKSOURCE_CORE 0x4u
#define BM_SYST_MASK 0xFFFFFFu

/* Fixed offsets of the sampling routine (see the table above). */
#define BM_POLL_OFFSET 2u    /* t_i = E + BM_POLL_OFFSET + BM_POLL_INSNS * i */
#define BM_POLL_INSNS 5u     /* instructions per poll iteration */
#define BM_WINDOW_OFFSET 36u /* first fine read at t_k + 36 */
#define BM_WINDOW_READS 4u   /* fine reads that may precede the tick */
#define BM_EXIT_OFFSET 44u   /* X = t_k + 44 */
#define BM_POLL_LIMIT 12u    /* polls before giving up (literal in the asm) */
#define BM_MAX_POLLS 9u      /* under -icount a tick shows within 9 polls */

/* Raw sample layout written by the naked routines. */
#define BM_RAW_NEW 0u   /* w4: value after the tick B2 */
#define BM_RAW_LEFT 1u  /* polls left when the loop ended (0: gave up) */
#define BM_RAW_OLD 2u   /* value seen by the last poll */
#define BM_RAW_W0 3u    /* w0..w3 at indices 3..6 */
#define BM_RAW_WORDS 7u

extern uint32_t bm__counter_raw_start[BM_RAW_WORDS];
extern uint32_t bm__counter_raw_read[BM_RAW_WORDS];
uint32_t bm__counter_raw_start[BM_RAW_WORDS];
uint32_t bm__counter_raw_read[BM_RAW_WORDS];

uint32_t bm__counter_finish(void);

/* The sampling routine; `tail` leaves it (bx lr, or b to the decoder). */
#define BM_COUNTER_SAMPLE_ASM(slot, tail)                               \
    "push {r4, r5, r6, r7}\n\t"                                         \
    "movw r0, #:lower16:" slot "\n\t"                                   \
    "movt r0, #:upper16:" slot "\n\t"                                   \
    "movw r1, #0xE018\n\t"                                              \
    "movt r1, #0xE000\n\t"                                              \
    "ldr r2, [r1]\n\t"                                                  \
    "movs r3, #12\n\t"                                                  \
    "1:\n\t"                                                            \
    "ldr r4, [r1]\n\t"                                                  \
    "cbz r3, 2f\n\t"                                                    \
    "subs r3, r3, #1\n\t"                                               \
    "cmp r4, r2\n\t"                                                    \
    "beq 1b\n\t"                                                        \
    ".rept 31\n\t"                                                      \
    "nop\n\t"                                                           \
    ".endr\n\t"                                                         \
    "ldr r5, [r1]\n\t"                                                  \
    "ldr r6, [r1]\n\t"                                                  \
    "ldr r7, [r1]\n\t"                                                  \
    "ldr r12, [r1]\n\t"                                                 \
    "ldr r2, [r1]\n\t"                                                  \
    "stmia r0, {r2, r3, r4, r5, r6, r7, r12}\n\t"                       \
    "pop {r4, r5, r6, r7}\n\t"                                          \
    tail "\n"                                                           \
    "2:\n\t"                                                            \
    "str r3, [r0, #4]\n\t"                                              \
    "pop {r4, r5, r6, r7}\n\t"                                          \
    tail "\n\t"

__attribute__((naked, noinline)) void bm_counter_start(void)
{
    __asm__ volatile(BM_COUNTER_SAMPLE_ASM("bm__counter_raw_start", "bx lr"));
}

__attribute__((naked, noinline)) uint32_t bm_counter_read(void)
{
    __asm__ volatile(BM_COUNTER_SAMPLE_ASM("bm__counter_raw_read", "b bm__counter_finish"));
}

/* Decode one raw sample into t_k (mod BM_COUNTER_WRAP, up to the run's
 * constant phase) and the poll count k. Returns false if inconsistent. */
static bool bm_counter_decode(const uint32_t raw[BM_RAW_WORDS], uint32_t *t_k, uint32_t *k)
{
    const uint32_t old = raw[BM_RAW_OLD];
    const uint32_t next = (old - 1u) & BM_SYST_MASK;
    const uint32_t polls = BM_POLL_LIMIT - raw[BM_RAW_LEFT];
    uint32_t j = 0u;
    uint32_t i;
    bool seen_next = false;
    if (raw[BM_RAW_LEFT] == 0u || polls == 0u || polls > BM_MAX_POLLS
        || raw[BM_RAW_NEW] != next) {
        return false;
    }
    for (i = 0u; i < BM_WINDOW_READS; ++i) {
        const uint32_t w = raw[BM_RAW_W0 + i];
        if (w == old && !seen_next) {
            ++j;
        } else if (w == next) {
            seen_next = true;
        } else {
            return false;
        }
    }
    *k = polls;
    *t_k = (BM_COUNTER_INSNS_PER_TICK * ((BM_SYST_MASK - next) & BM_SYST_MASK) + BM_COUNTER_WRAP
            - BM_WINDOW_OFFSET - j)
           % BM_COUNTER_WRAP;
    return true;
}

uint32_t bm__counter_finish(void)
{
    uint32_t t_start;
    uint32_t t_read;
    uint32_t k_start;
    uint32_t k_read;
    uint32_t exit_start;
    uint32_t entry_read;
    if (!bm_counter_decode(bm__counter_raw_start, &t_start, &k_start)
        || !bm_counter_decode(bm__counter_raw_read, &t_read, &k_read)) {
        return BM_COUNTER_INVALID;
    }
    exit_start = (t_start + BM_EXIT_OFFSET) % BM_COUNTER_WRAP;
    entry_read = (t_read + BM_COUNTER_WRAP - BM_POLL_OFFSET - BM_POLL_INSNS * k_read)
                 % BM_COUNTER_WRAP;
    return (entry_read + 2u * BM_COUNTER_WRAP - exit_start - 1u) % BM_COUNTER_WRAP;
}

void bm_counter_init(void)
{
    BM_SYST_CSR = 0u;
    BM_SYST_RVR = BM_SYST_MASK;
    BM_SYST_CVR = 0u;
    BM_SYST_CSR = BM_SYST_CSR_CLKSOURCE_CORE | BM_SYST_CSR_ENABLE;
    while (BM_SYST_CVR == 0u) {
        /* wait for the first reload */
    }
}

uint32_t bm_counter_ticks(void)
{
    return (BM_SYST_MASK - BM_SYST_CVR) & BM_SYST_MASK;
}

void bm_counter_report(const char *label, uint32_t count)
{
    bm_puts("bm-count ");
    bm_puts(label);
    bm_puts(" ");
    bm_put_u32(count);
    bm_puts("\n");
}
