/*
 * driver.c - runs the fixture library on an input file and prints every
 * result as float32 bits. Input: FX_N floats a, FX_N floats b, then
 * FX_SAMPLES filter input samples (raw little-endian float32).
 */
#include "fixture_io.h"
#include "fixture_lib.h"

#define FX_N 16u
#define FX_SAMPLES 64u

static uint32_t fx_bits(float value)
{
    union {
        float f;
        uint32_t u;
    } pun;
    pun.f = value;
    return pun.u;
}

int fx_run(const char *input_path)
{
    static float data[2u * FX_N + FX_SAMPLES];
    fx_biquad_t filter = {0.0675f, 0.1349f, 0.0675f, -1.1430f, 0.4128f, 0.0f, 0.0f};
    uint32_t i;
    if (fx_io_read_floats(input_path, data, 2u * FX_N + FX_SAMPLES) != 0) {
        return 2;
    }
    fx_io_print_bits("dot", fx_bits(fx_dot(data, &data[FX_N], FX_N)));
    fx_io_print_bits("mean", fx_bits(fx_mean_product(data, &data[FX_N], FX_N)));
    for (i = 0u; i < FX_SAMPLES; ++i) {
        fx_io_print_bits("y", fx_bits(fx_biquad_step(&filter, data[2u * FX_N + i])));
    }
    fx_io_print_bits("s1", fx_bits(filter.s1));
    fx_io_print_bits("s2", fx_bits(filter.s2));
    return 0;
}
