/*
 * bm_counter.h - exact instruction counter for the emulated Cortex-M4.
 *
 * qemu-system-arm does not emulate the DWT cycle counter. Run with
 * `-icount shift=0`: every guest instruction then advances the virtual
 * clock by exactly 1 ns, and SysTick, clocked from the 25 MHz MPS2 SYSCLK,
 * ticks once every 40 instructions. A SysTick read alone resolves
 * 40 instructions; bm_counter_start()/bm_counter_read() refine it to one
 * instruction with a vernier: each of them polls SysTick until it ticks
 * (5-instruction loop), then reads it again on five consecutive
 * instructions around the following tick, exactly 40 instructions later,
 * which pins the phase of the core relative to the tick exactly (see
 * bm_counter.c for the instruction-by-instruction timing).
 * Emulation under -icount is deterministic and qemu makes every device
 * read see the exact instruction count, so the count is exact and
 * repeatable: it is the number of instructions the core executes between
 * the return of bm_counter_start() and the `bl` that calls
 * bm_counter_read() (that `bl` excluded). Back-to-back calls give 0.
 *
 * What is counted: retired instructions as qemu's TCG counts them (each
 * Thumb instruction once, including ones skipped by an IT block). It is
 * NOT a cycle count: a real Cortex-M4 needs >= 1 cycle per instruction
 * (loads 2, VDIV.F32/VSQRT.F32 14, taken branches 2-4, wait states).
 *
 * Resolution and offset: exact (1 instruction); validated in
 * tests/toolchain/test_toolchain.py on 0..45, 1000 and 12345 nops (every phase of
 * the tick), counted asm loops and a C loop. The offset is 0: no
 * calibration constant is subtracted; the routine's own instructions
 * before its first SysTick read, and after its last, are accounted for
 * exactly from their fixed paths (see bm_counter.c).
 *
 * Cost outside the region: bm_counter_start() takes 51-91 instructions
 * (it waits for a tick), a start/read pair seen from an enclosing
 * measurement 240-250. The measured region itself is not perturbed.
 *
 * Pitfalls (the counter is right, the region is not what you meant):
 *   - store or use the result: `return bm_counter_read();` may compile to
 *     a tail call (`pop; b bm_counter_read`), and the epilogue is counted;
 *   - GCC may place a literal pool, and the `b` over it, inside a long
 *     function: measure inside small functions;
 *   - argument set-up and result moves of a measured call are counted.
 *
 * Limits: a region must be shorter than BM_COUNTER_WRAP instructions
 * (SysTick is 24 bits); interrupts taken inside it are counted. Without
 * -icount shift=0 the phase checks fail and bm_counter_read() returns
 * BM_COUNTER_INVALID (or, rarely, a meaningless value); without
 * bm_counter_init() (SysTick stopped) the polls give up and it returns
 * BM_COUNTER_INVALID.
 *
 * The counter owns SysTick (no SysTick interrupt). No libc.
 */
#ifndef BM_COUNTER_H
#define BM_COUNTER_H

#include <stdint.h>

/* Emulated instructions per SysTick tick: 1e9 ns/s / 2^shift / 25 MHz. */
#define BM_COUNTER_INSNS_PER_TICK 40u

/* Period of the counter in instructions (2^24 SysTick ticks). */
#define BM_COUNTER_WRAP (BM_COUNTER_INSNS_PER_TICK * 0x1000000u)

/* Returned by bm_counter_read() when a sample is inconsistent (not run
 * under -icount shift=0, or bm_counter_init() not called). */
#define BM_COUNTER_INVALID 0xFFFFFFFFu

/* Start SysTick free-running from the core clock (reload 0xFFFFFF, no
 * interrupt) and wait for its first reload. Call once before use. */
void bm_counter_init(void);

/* Mark the start of a measured region. */
void bm_counter_start(void);

/* Instructions executed since the return of the last bm_counter_start(),
 * excluding the call of bm_counter_read() itself; BM_COUNTER_INVALID on
 * an inconsistent sample. */
uint32_t bm_counter_read(void);

/* Raw SysTick ticks elapsed since bm_counter_init(), modulo 2^24
 * (40 instructions per tick under -icount shift=0). */
uint32_t bm_counter_ticks(void);

/* Print "bm-count <label> <count>\n" on standard output (semihosting);
 * tflm_codegen.firmware_sim.toolchain.qemu.parse_counts() reads these lines back. */
void bm_counter_report(const char *label, uint32_t count);

#endif /* BM_COUNTER_H */
