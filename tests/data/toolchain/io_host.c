/* io_host.c - host (L1) backend of fixture_io.h: stdio, input path in argv[1]. */
#include <stdio.h>

#include "fixture_io.h"

int fx_io_read_floats(const char *path, float *out, uint32_t n)
{
    FILE *f = fopen(path, "rb");
    size_t got;
    if (f == NULL) {
        return 1;
    }
    got = fread(out, sizeof(float), (size_t)n, f);
    (void)fclose(f);
    return got == (size_t)n ? 0 : 1;
}

void fx_io_print_bits(const char *label, uint32_t bits)
{
    printf("%s %08lx\n", label, (unsigned long)bits);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s INPUT\n", argv[0]);
        return 2;
    }
    return fx_run(argv[1]);
}
