/*
 * pil_profile.h - execution profile of the PIL image: exact instruction counts of
 * every receive, every process and every sample, kept in RAM for the harness.
 *
 * The application port measures each call of <name>_app_rx and <name>_app_process
 * with the instruction counter (bm_counter.h, exact under qemu -icount shift=0) and
 * hands the count here:
 *   rx       one <name>_app_rx call (UART receive interrupt), argument set-up included;
 *   process  one <name>_app_process call that stepped the observer: step, estimate
 *            frames packed and handed to <name>_port_send (which queues their slcan
 *            lines); calls that did not step (supervision, status) are only counted
 *            and their largest kept;
 *   sample   every rx and process instruction since the previous sample's step (for
 *            the first sample of a boot: since its first received frame), up to and
 *            including the call that stepped: the application's work per sample.
 * Not counted: the UART byte handling and slcan parsing (the emulated link's cost; a
 * drive's CAN controller delivers whole frames), exception entry and return, and the
 * counter's own instructions.
 *
 * Each kind goes into a ring of PIL_PROFILE_CAPACITY entries (the last ones are kept
 * when a run is longer); the harness reads `pil_profile` from the guest's memory after
 * the run (qemu monitor `pmemsave`, address and size from the ELF's symbol table), so
 * the profile costs no bus traffic. Layout: PIL_PROFILE_WORDS header words (below, in
 * order), then the rings rx, process, sample, all uint32_t, little-endian.
 *
 * Call context: pil_profile_init() once before interrupts are enabled; pil_profile_add()
 * from the interrupt, or from the main loop with interrupts masked. No libc.
 */
#ifndef PIL_PROFILE_H
#define PIL_PROFILE_H

#include <stdbool.h>
#include <stdint.h>

/* Entries of each ring (samples and process calls; rx calls: twice as many). */
#define PIL_PROFILE_CAPACITY 16384u

/* pil_profile.magic of an initialized profile ("PILP"). */
#define PIL_PROFILE_MAGIC 0x50494C50u

/* Header words before the rings. */
#define PIL_PROFILE_WORDS 11u

/* Kind of a measured call. */
typedef enum { PIL_PROFILE_RX = 0, PIL_PROFILE_PROCESS = 1 } pil_profile_kind_t;

typedef struct {
    uint32_t magic;               /* PIL_PROFILE_MAGIC */
    uint32_t capacity;            /* PIL_PROFILE_CAPACITY */
    uint32_t rx_calls;            /* rx counts recorded; ring slot = calls % (2 capacity) */
    uint32_t process_calls;       /* process calls that stepped; slot = calls % capacity */
    uint32_t samples;             /* samples recorded; slot = samples % capacity */
    uint32_t idle_calls;          /* process calls that did not step */
    uint32_t idle_max;            /* most instructions of one of them */
    uint32_t invalid;             /* counts the counter could not take (not under icount) */
    uint32_t pending;             /* instructions of the sample in progress */
    uint32_t steps;               /* the application's step count after the last call */
    uint32_t state;               /* the application's state after the last call */
    uint32_t rx[2u * PIL_PROFILE_CAPACITY];
    uint32_t process[PIL_PROFILE_CAPACITY];
    uint32_t sample[PIL_PROFILE_CAPACITY];
} pil_profile_t;

/* The profile the harness reads. */
extern pil_profile_t pil_profile;

/* Empty the profile (at start-up). */
void pil_profile_init(void);

/* One measured call of `kind` that took `count` instructions (BM_COUNTER_INVALID:
 * counted as invalid), after which the application has made `steps` steps and is in
 * `state`; a call that raised the step count stepped the observer: it ends a sample. */
void pil_profile_add(pil_profile_kind_t kind, uint32_t count, uint32_t steps,
                     uint32_t state);

#endif /* PIL_PROFILE_H */
