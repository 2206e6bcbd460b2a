/*
 * modes.c - exercises the error paths of the bare-metal port and of
 * firmware_sim.qemu.run_semihosted. The first semihosting argument picks:
 *   exit7   return 7 from main (exit status pass-through);
 *   fault   execute an undefined instruction (fault handler, status 70);
 *   hang    spin forever (host-side timeout);
 *   float   float arithmetic right after reset (the FPU must be enabled);
 *   echo    print the remaining arguments, one per line;
 *   noinit  use the instruction counter without bm_counter_init().
 */
#include "bm_counter.h"
#include "bm_semihost.h"

static bool streq(const char *a, const char *b)
{
    while (*a != '\0' && *a == *b) {
        ++a;
        ++b;
    }
    return *a == *b;
}

static volatile float fx_x = 3.0f;

int main(void)
{
    static char cmdline[256];
    static char word[128];
    uint32_t i;
    if (!bm_get_cmdline(cmdline, sizeof cmdline)
        || !bm_cmdline_word(cmdline, 1u, word, sizeof word)) {
        bm_eputs("usage: modes.elf exit7|fault|hang|float|echo ARGS|noinit\n");
        return 2;
    }
    if (streq(word, "exit7")) {
        return 7;
    }
    if (streq(word, "fault")) {
        __asm__ volatile("udf #0");
    }
    if (streq(word, "hang")) {
        for (;;) {
            __asm__ volatile("nop");
        }
    }
    if (streq(word, "float")) {
        bm_put_f32_bits(fx_x / 7.0f);
        bm_puts("\n");
        return 0;
    }
    if (streq(word, "echo")) {
        for (i = 2u; bm_cmdline_word(cmdline, i, word, sizeof word); ++i) {
            bm_puts(word);
            bm_puts("\n");
        }
        return 0;
    }
    if (streq(word, "noinit")) {
        bm_counter_start();
        bm_counter_report("noinit", bm_counter_read());
        return 0;
    }
    bm_eputs("unknown mode\n");
    return 2;
}
