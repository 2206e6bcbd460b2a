/*
 * count.c - known-count fixture of the instruction counter (bm_counter.h).
 *
 * Each measurement is bm_counter_start(); <region>; bm_counter_read();
 * with a region whose instruction count is known from the source:
 *   nopN      N `nop`s (one instruction each); N = 0..45 covers every
 *             phase of the 40-instruction SysTick tick, plus 1000, 12345;
 *   loopN     `movw r3, #N; 1: subs r3, r3, #1; bne 1b` = 1 + 2*N;
 *   dotN      fx_dot over N elements (C loop; the test checks that the
 *             count grows by exactly the loop length of its disassembly);
 *   biquad    one fx_biquad_step call (reported only).
 * Results are printed as "bm-count <label> <count>".
 *
 * Every measurement sits in its own small noinline function: GCC cannot
 * see the size of an asm block, so in a long function it may drop a
 * literal pool, and the branch over it, into a measured region (the
 * counter then rightly counts that extra `b`). The result of
 * bm_counter_read() is stored, so that the call is never a tail call (a
 * `b bm_counter_read` after the epilogue would count the epilogue).
 */
#include "bm_counter.h"
#include "bm_semihost.h"
#include "fixture_lib.h"

#define STR_(x) #x
#define STR(x) STR_(x)

static volatile uint32_t fx_count;

#define DEFINE_NOPS(n)                                                  \
    static void nops_##n(void) __attribute__((noinline));              \
    static void nops_##n(void)                                          \
    {                                                                   \
        bm_counter_start();                                             \
        __asm__ volatile(".rept " STR(n) "\n\tnop\n\t.endr");           \
        fx_count = bm_counter_read();                                   \
    }

#define DEFINE_LOOP(n)                                                  \
    static void loop_##n(void) __attribute__((noinline));              \
    static void loop_##n(void)                                          \
    {                                                                   \
        bm_counter_start();                                             \
        __asm__ volatile("movw r3, #" STR(n) "\n"                       \
                         "1:\n\t"                                       \
                         "subs r3, r3, #1\n\t"                          \
                         "bne 1b" ::: "r3", "cc");                      \
        fx_count = bm_counter_read();                                   \
    }

#define REPORT_NOPS(n) (nops_##n(), bm_counter_report("nop" STR(n), fx_count))
#define REPORT_LOOP(n) (loop_##n(), bm_counter_report("loop" STR(n), fx_count))

DEFINE_NOPS(0) DEFINE_NOPS(1) DEFINE_NOPS(2) DEFINE_NOPS(3) DEFINE_NOPS(4)
DEFINE_NOPS(5) DEFINE_NOPS(6) DEFINE_NOPS(7) DEFINE_NOPS(8) DEFINE_NOPS(9)
DEFINE_NOPS(10) DEFINE_NOPS(11) DEFINE_NOPS(12) DEFINE_NOPS(13) DEFINE_NOPS(14)
DEFINE_NOPS(15) DEFINE_NOPS(16) DEFINE_NOPS(17) DEFINE_NOPS(18) DEFINE_NOPS(19)
DEFINE_NOPS(20) DEFINE_NOPS(21) DEFINE_NOPS(22) DEFINE_NOPS(23) DEFINE_NOPS(24)
DEFINE_NOPS(25) DEFINE_NOPS(26) DEFINE_NOPS(27) DEFINE_NOPS(28) DEFINE_NOPS(29)
DEFINE_NOPS(30) DEFINE_NOPS(31) DEFINE_NOPS(32) DEFINE_NOPS(33) DEFINE_NOPS(34)
DEFINE_NOPS(35) DEFINE_NOPS(36) DEFINE_NOPS(37) DEFINE_NOPS(38) DEFINE_NOPS(39)
DEFINE_NOPS(40) DEFINE_NOPS(41) DEFINE_NOPS(42) DEFINE_NOPS(43) DEFINE_NOPS(44)
DEFINE_NOPS(45) DEFINE_NOPS(1000) DEFINE_NOPS(12345)
DEFINE_LOOP(1) DEFINE_LOOP(100) DEFINE_LOOP(10000)

static float fx_a[64];
static float fx_b[64];
static volatile float fx_sink;

static uint32_t measure_dot(uint32_t n) __attribute__((noinline));

static uint32_t measure_dot(uint32_t n)
{
    float r;
    uint32_t count;
    bm_counter_start();
    r = fx_dot(fx_a, fx_b, n);
    count = bm_counter_read();
    fx_sink = r;
    return count;
}

static uint32_t measure_biquad(fx_biquad_t *f, float x) __attribute__((noinline));

static uint32_t measure_biquad(fx_biquad_t *f, float x)
{
    float y;
    uint32_t count;
    bm_counter_start();
    y = fx_biquad_step(f, x);
    count = bm_counter_read();
    fx_sink = y;
    return count;
}

int main(void)
{
    fx_biquad_t f = {0.0675f, 0.1349f, 0.0675f, -1.1430f, 0.4128f, 0.0f, 0.0f};
    uint32_t i;
    bm_counter_init();
    REPORT_NOPS(0); REPORT_NOPS(1); REPORT_NOPS(2); REPORT_NOPS(3); REPORT_NOPS(4);
    REPORT_NOPS(5); REPORT_NOPS(6); REPORT_NOPS(7); REPORT_NOPS(8); REPORT_NOPS(9);
    REPORT_NOPS(10); REPORT_NOPS(11); REPORT_NOPS(12); REPORT_NOPS(13); REPORT_NOPS(14);
    REPORT_NOPS(15); REPORT_NOPS(16); REPORT_NOPS(17); REPORT_NOPS(18); REPORT_NOPS(19);
    REPORT_NOPS(20); REPORT_NOPS(21); REPORT_NOPS(22); REPORT_NOPS(23); REPORT_NOPS(24);
    REPORT_NOPS(25); REPORT_NOPS(26); REPORT_NOPS(27); REPORT_NOPS(28); REPORT_NOPS(29);
    REPORT_NOPS(30); REPORT_NOPS(31); REPORT_NOPS(32); REPORT_NOPS(33); REPORT_NOPS(34);
    REPORT_NOPS(35); REPORT_NOPS(36); REPORT_NOPS(37); REPORT_NOPS(38); REPORT_NOPS(39);
    REPORT_NOPS(40); REPORT_NOPS(41); REPORT_NOPS(42); REPORT_NOPS(43); REPORT_NOPS(44);
    REPORT_NOPS(45); REPORT_NOPS(1000); REPORT_NOPS(12345);
    REPORT_LOOP(1); REPORT_LOOP(100); REPORT_LOOP(10000);
    for (i = 0u; i < 64u; ++i) {
        fx_a[i] = (float)i * 0.25f;
        fx_b[i] = 1.0f - (float)i * 0.125f;
    }
    bm_counter_report("dot0", measure_dot(0u));
    bm_counter_report("dot1", measure_dot(1u));
    bm_counter_report("dot2", measure_dot(2u));
    bm_counter_report("dot16", measure_dot(16u));
    bm_counter_report("dot64", measure_dot(64u));
    bm_counter_report("biquad", measure_biquad(&f, 0.5f));
    bm_counter_report("ticks", bm_counter_ticks());
    return 0;
}
