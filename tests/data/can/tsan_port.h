/* tsan_port.h - lock hooks of the ThreadSanitizer test port (tests/build/test_can_threads.py).
 * Force-included into every source of the build (-include), so that the application's
 * TFLM_PORT_LOCK/UNLOCK (for a folder with `name: tflm`), defined on the command line as these functions, have prototypes. */
#ifndef TSAN_PORT_H
#define TSAN_PORT_H

void tsan_port_lock(void *port);
void tsan_port_unlock(void *port);

#endif /* TSAN_PORT_H */
