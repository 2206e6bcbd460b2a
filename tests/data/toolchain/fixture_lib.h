/*
 * fixture_lib.h - float32 fixture library for tests/toolchain/test_toolchain.py.
 *
 * Dependency-free C99 in the style of generated observer code: a dot
 * product and one step of a biquad filter (direct form II transposed).
 */
#ifndef FIXTURE_LIB_H
#define FIXTURE_LIB_H

#include <stdint.h>

typedef struct {
    float b0, b1, b2; /* numerator coefficients */
    float a1, a2;     /* denominator coefficients (a0 = 1) */
    float s1, s2;     /* state */
} fx_biquad_t;

/* Sum of a[i] * b[i] for i < n, accumulated left to right in float32. */
float fx_dot(const float *a, const float *b, uint32_t n);

/* fx_dot(a, b, n) / n (n > 0). */
float fx_mean_product(const float *a, const float *b, uint32_t n);

/* Advance the filter by one input sample x; returns the output sample. */
float fx_biquad_step(fx_biquad_t *f, float x);

#endif /* FIXTURE_LIB_H */
