/* tsan_port.c - a two-context test port of the generated CAN application, for
 * ThreadSanitizer (tests/toolchain/test_can_threads.py).
 *
 * Usage: tsan_port EVENTS MODE ROUNDS    (MODE: event or periodic)
 *
 * EVENTS holds the replay records of tflm_codegen.firmware_sim.toolchain.can_app.write_events
 * (frames only are used). An "interrupt" thread calls tflm_app_rx for every frame, in
 * order, ROUNDS times over (the times move on by the span of the file each round), and
 * publishes the time of the frame it handled last; the "task" thread meanwhile calls
 * tflm_app_process with that time, as fast as it can, and once more after the
 * interrupt thread has finished. The lock hooks are a pthread mutex in the port,
 * tflm_port_lock/unlock, taken when every file is compiled with -DTFLM_PORT_LOCK_FUNCTIONS
 * (tflm_port.h); built without it the application's default (nothing) is left, which
 * ThreadSanitizer must report as a data race. For a folder with `name: tflm`.
 *
 * Prints "frames N accepted A counted C steps S sent T state X".
 */
#define _POSIX_C_SOURCE 200809L

#include <pthread.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tflm_app.h"

#define RECORD_SIZE 76u
#define MAX_FRAMES 4096u

typedef struct {
    pthread_mutex_t mutex;
    unsigned long sent; /* frames the application sent (task thread only) */
} tsan_port_t;

typedef struct {
    tflm_app_t app;
    tsan_port_t port;
    tflm_frame_t frames[MAX_FRAMES];
    uint32_t times[MAX_FRAMES];
    uint32_t count;
    uint32_t span_us;
    unsigned rounds;
    unsigned long accepted;
    uint32_t published_us; /* __atomic: time of the last frame rx handled */
    int done;              /* __atomic: the interrupt thread has finished */
} tsan_run_t;

#ifdef TFLM_PORT_LOCK_FUNCTIONS
void tflm_port_lock(void *port)
{
    (void)pthread_mutex_lock(&((tsan_port_t *)port)->mutex);
}

void tflm_port_unlock(void *port)
{
    (void)pthread_mutex_unlock(&((tsan_port_t *)port)->mutex);
}
#endif

bool tflm_port_send(void *port, const tflm_frame_t *frame)
{
    (void)frame;
    ++((tsan_port_t *)port)->sent;
    return true;
}

static uint32_t read_u32(const unsigned char *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16)
           | ((uint32_t)p[3] << 24);
}

static void *interrupt_thread(void *arg)
{
    tsan_run_t *run = (tsan_run_t *)arg;
    unsigned round;
    uint32_t i;
    for (round = 0u; round < run->rounds; ++round) {
        for (i = 0u; i < run->count; ++i) {
            uint32_t now_us = run->times[i] + round * run->span_us;
            if (tflm_app_rx(&run->app, &run->frames[i], now_us) == TFLM_APP_RX_ACCEPTED) {
                ++run->accepted;
            }
            __atomic_store_n(&run->published_us, now_us, __ATOMIC_RELEASE);
            (void)sched_yield(); /* let the task interleave, as between two interrupts */
        }
    }
    __atomic_store_n(&run->done, 1, __ATOMIC_RELEASE);
    return NULL;
}

static void *task_thread(void *arg)
{
    tsan_run_t *run = (tsan_run_t *)arg;
    while (!__atomic_load_n(&run->done, __ATOMIC_ACQUIRE)) {
        tflm_app_process(&run->app, __atomic_load_n(&run->published_us, __ATOMIC_ACQUIRE));
    }
    return NULL;
}

static int load(tsan_run_t *run, const char *path)
{
    unsigned char record[RECORD_SIZE];
    FILE *input = fopen(path, "rb");
    if (input == NULL) {
        return -1;
    }
    while (run->count < MAX_FRAMES && fread(record, 1u, RECORD_SIZE, input) == RECORD_SIZE) {
        tflm_frame_t *frame = &run->frames[run->count];
        if (record[4] != 0u) {
            continue;
        }
        run->times[run->count] = read_u32(&record[0]);
        frame->flags = record[5];
        frame->len = record[6];
        frame->id = read_u32(&record[8]);
        memcpy(frame->data, &record[12], sizeof frame->data);
        ++run->count;
    }
    (void)fclose(input);
    return run->count > 0u ? 0 : -1;
}

int main(int argc, char **argv)
{
    static tsan_run_t run;
    pthread_t interrupt;
    pthread_t task;
    unsigned long counted = 0u;
    unsigned i;
    if (argc != 4 || load(&run, argv[1]) != 0) {
        fprintf(stderr, "usage: %s EVENTS event|periodic ROUNDS\n", argv[0]);
        return 2;
    }
    run.rounds = (unsigned)strtoul(argv[3], NULL, 10);
    run.span_us = run.times[run.count - 1u] - run.times[0] + 1000u;
    (void)pthread_mutex_init(&run.port.mutex, NULL);
    tflm_app_init(&run.app, strcmp(argv[2], "periodic") == 0 ? TFLM_APP_PERIODIC
                                                             : TFLM_APP_EVENT,
                  0.0f, &run.port);
    tflm_app_process(&run.app, 0u);
    if (pthread_create(&task, NULL, task_thread, &run) != 0
        || pthread_create(&interrupt, NULL, interrupt_thread, &run) != 0) {
        return 1;
    }
    (void)pthread_join(interrupt, NULL);
    (void)pthread_join(task, NULL);
    tflm_app_process(&run.app, run.published_us);
    for (i = 0u; i < (unsigned)TFLM_APP_RX_NRESULTS; ++i) {
        counted += run.app.mailbox.rx_count[i];
    }
    printf("frames %lu accepted %lu counted %lu steps %lu sent %lu state %d\n",
           (unsigned long)run.count * run.rounds, run.accepted, counted,
           (unsigned long)run.app.steps, run.port.sent, (int)run.app.state);
    return 0;
}
