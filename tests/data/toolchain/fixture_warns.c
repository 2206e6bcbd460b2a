/* fixture_warns.c - must fail under -Werror: implicit narrowing and a
 * function without a previous prototype. */
#include <stdint.h>

int32_t fx_narrow(int64_t x)
{
    return x;
}
