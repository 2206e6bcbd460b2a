/*
 * fixture_io.h - I/O seam of the fixture driver, implemented once for the
 * host (io_host.c, stdio) and once for the emulated target (io_arm.c,
 * semihosting), so the same driver.c runs on both rungs.
 */
#ifndef FIXTURE_IO_H
#define FIXTURE_IO_H

#include <stdint.h>

/* Read exactly n float32 values (raw little-endian) from a file.
 * Returns 0 on success, non-zero on error. */
int fx_io_read_floats(const char *path, float *out, uint32_t n);

/* Print "<label> <8 hex digits>\n" (the uint32 bit pattern). */
void fx_io_print_bits(const char *label, uint32_t bits);

/* Run the fixture on an input file; returns the exit status. */
int fx_run(const char *input_path);

#endif /* FIXTURE_IO_H */
