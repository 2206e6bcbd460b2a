/* io_arm.c - emulated target (L3) backend of fixture_io.h: semihosting,
 * input path = second word of the semihosting command line. */
#include "bm_semihost.h"
#include "fixture_io.h"

int fx_io_read_floats(const char *path, float *out, uint32_t n)
{
    const size_t len = (size_t)n * sizeof(float);
    const int32_t h = bm_file_open(path, BM_OPEN_RB);
    int32_t got;
    if (h < 0) {
        return 1;
    }
    got = bm_file_read(h, out, len);
    (void)bm_file_close(h);
    return (got >= 0 && (size_t)got == len) ? 0 : 1;
}

void fx_io_print_bits(const char *label, uint32_t bits)
{
    bm_puts(label);
    bm_puts(" ");
    bm_put_hex32(bits);
    bm_puts("\n");
}

int main(void)
{
    static char cmdline[512];
    static char path[512];
    if (!bm_get_cmdline(cmdline, sizeof cmdline)
        || !bm_cmdline_word(cmdline, 1u, path, sizeof path)) {
        bm_eputs("usage: fw.elf INPUT\n");
        return 2;
    }
    return fx_run(path);
}
