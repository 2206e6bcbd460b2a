/* fixture_lib.c - see fixture_lib.h. */
#include "fixture_lib.h"

float fx_dot(const float *a, const float *b, uint32_t n)
{
    float acc = 0.0f;
    uint32_t i;
    for (i = 0u; i < n; ++i) {
        acc += a[i] * b[i];
    }
    return acc;
}

float fx_mean_product(const float *a, const float *b, uint32_t n)
{
    return fx_dot(a, b, n) / (float)n;
}

float fx_biquad_step(fx_biquad_t *f, float x)
{
    const float y = f->b0 * x + f->s1;
    f->s1 = f->b1 * x - f->a1 * y + f->s2;
    f->s2 = f->b2 * x - f->a2 * y;
    return y;
}
