/* fixture_double.c - uses double on purpose: the forbidden-double detector
 * must report __aeabi_f2d / __aeabi_dmul / __aeabi_d2f for it. Explicit
 * casts keep it warning-free under the strict flags. */
#include "fixture_double.h"

float fx_scale_double(float x)
{
    return (float)((double)x * 0.1);
}
