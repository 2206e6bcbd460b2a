/*
 * pil_profile.c - execution profile rings of the PIL image (see pil_profile.h).
 */
#include "pil_profile.h"

#include "bm_counter.h"

pil_profile_t pil_profile;

void pil_profile_init(void)
{
    pil_profile.magic = PIL_PROFILE_MAGIC;
    pil_profile.capacity = PIL_PROFILE_CAPACITY;
    pil_profile.rx_calls = 0u;
    pil_profile.process_calls = 0u;
    pil_profile.samples = 0u;
    pil_profile.idle_calls = 0u;
    pil_profile.idle_max = 0u;
    pil_profile.invalid = 0u;
    pil_profile.pending = 0u;
    pil_profile.steps = 0u;
    pil_profile.state = 0u;
}

void pil_profile_add(pil_profile_kind_t kind, uint32_t count, uint32_t steps,
                     uint32_t state)
{
    const bool stepped = steps != pil_profile.steps;
    pil_profile.steps = steps;
    pil_profile.state = state;
    if (count == BM_COUNTER_INVALID) {
        ++pil_profile.invalid;
        return;
    }
    if (kind == PIL_PROFILE_RX) {
        pil_profile.rx[pil_profile.rx_calls % (2u * PIL_PROFILE_CAPACITY)] = count;
        ++pil_profile.rx_calls;
    } else if (stepped) {
        pil_profile.process[pil_profile.process_calls % PIL_PROFILE_CAPACITY] = count;
        ++pil_profile.process_calls;
    } else {
        ++pil_profile.idle_calls;
        pil_profile.idle_max = count > pil_profile.idle_max ? count : pil_profile.idle_max;
    }
    /* Supervision before the first frame of a boot (rx_calls still 0) spans the boot's
     * idle periods, not one sample time: it is part of no sample. */
    if (stepped || (pil_profile.rx_calls != 0u)) {
        pil_profile.pending += count;
    }
    if (stepped) {
        pil_profile.sample[pil_profile.samples % PIL_PROFILE_CAPACITY] = pil_profile.pending;
        ++pil_profile.samples;
        pil_profile.pending = 0u;
    }
}
