/*
 * bm_semihost.h - ARM semihosting helpers for the bare-metal Cortex-M4 port.
 *
 * Part of the tflm-codegen bare-metal runtime for qemu-system-arm
 * -M mps2-an386 -cpu cortex-m4 (run with -semihosting-config enable=on).
 * Every call traps to the debugger/emulator with `bkpt 0xAB`; on real
 * hardware without a debugger attached such a call faults, so these helpers
 * are meant for the emulated target and for debug builds only.
 *
 * No libc is used: the helpers need only <stdint.h>, <stddef.h> and
 * <stdbool.h>. All strings are NUL-terminated byte strings.
 *
 * Operations used (ARM "Semihosting for AArch32 and AArch64", v2.0):
 *   SYS_OPEN (0x01), SYS_CLOSE (0x02), SYS_WRITE0 (0x04), SYS_WRITE (0x05),
 *   SYS_READ (0x06), SYS_FLEN (0x0C), SYS_GET_CMDLINE (0x15),
 *   SYS_EXIT (0x18) and SYS_EXIT_EXTENDED (0x20).
 */
#ifndef BM_SEMIHOST_H
#define BM_SEMIHOST_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Open modes of SYS_OPEN (index into the fopen() mode table). */
#define BM_OPEN_RB 1 /* "rb": read, binary */
#define BM_OPEN_WB 5 /* "wb": write, truncate, binary */
#define BM_OPEN_AB 9 /* "ab": append, binary */

/* Raw semihosting trap: operation number `op`, parameter word `arg`
 * (usually the address of a parameter block). Returns r0 of the host. */
int32_t bm_semihost_call(int32_t op, const void *arg);

/* Write a NUL-terminated string to the host's standard output
 * (SYS_WRITE on ":tt" opened for writing). Results go here. */
void bm_puts(const char *s);

/* Write a NUL-terminated string to the host's standard error
 * (SYS_WRITE on ":tt" opened for appending). Diagnostics go here. */
void bm_eputs(const char *s);

/* Write a NUL-terminated string to the semihosting debug console
 * (SYS_WRITE0; qemu 7.2 sends it to its standard error). */
void bm_debug_puts(const char *s);

/* Write `len` bytes to the host's standard output. Returns true when
 * every byte was written. */
bool bm_write_stdout(const void *buf, size_t len);

/* Write the 8 lower-case hex digits of `value` (no prefix, no newline). */
void bm_put_hex32(uint32_t value);

/* Write `value` in decimal (no newline). */
void bm_put_u32(uint32_t value);

/* Write the IEEE-754 bit pattern of a float32 as 8 hex digits, i.e. the
 * same text as printf("%08lx", (unsigned long)bits) on the host. */
void bm_put_f32_bits(float value);

/* Reinterpret a float32 as its uint32 bit pattern (no conversion). */
uint32_t bm_f32_bits(float value);

/* Open a host file (SYS_OPEN). `mode` is one of BM_OPEN_*.
 * Returns a non-negative handle, or -1 on error. */
int32_t bm_file_open(const char *path, int32_t mode);

/* Read up to `len` bytes (SYS_READ). Returns the number of bytes read
 * (0 at end of file), or -1 on error. */
int32_t bm_file_read(int32_t handle, void *buf, size_t len);

/* Write `len` bytes (SYS_WRITE). Returns true when all were written. */
bool bm_file_write(int32_t handle, const void *buf, size_t len);

/* Length of an open file in bytes (SYS_FLEN), or -1 on error. */
int32_t bm_file_length(int32_t handle);

/* Close a handle (SYS_CLOSE). Returns true on success. */
bool bm_file_close(int32_t handle);

/* Copy the command line given to the emulator (SYS_GET_CMDLINE) into
 * `buf` (NUL-terminated, at most `len` bytes including the NUL). With
 * qemu it is the space-separated list of `-semihosting-config arg=`
 * values, the first one being the image name. Returns true on success. */
bool bm_get_cmdline(char *buf, size_t len);

/* Return the `index`-th space-separated word of `cmdline` in `out`
 * (NUL-terminated, at most `len` bytes). Returns true when it exists
 * and fits. Words cannot contain spaces. */
bool bm_cmdline_word(const char *cmdline, uint32_t index, char *out, size_t len);

/* Terminate the emulation with exit status `status` (SYS_EXIT_EXTENDED,
 * ADP_Stopped_ApplicationExit). Never returns. */
void bm_exit(int32_t status) __attribute__((noreturn));

#endif /* BM_SEMIHOST_H */
