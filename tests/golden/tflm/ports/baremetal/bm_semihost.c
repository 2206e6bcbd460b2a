/*
 * bm_semihost.c - ARM semihosting helpers for the bare-metal Cortex-M4 port.
 *
 * See bm_semihost.h for the API. Each helper fills a parameter block of
 * 32-bit words and traps with `bkpt 0xAB` (Thumb semihosting). The calls
 * are synchronous: the emulator performs the host I/O and resumes the core
 * after the breakpoint with the result in r0. Under qemu -icount the host
 * work takes no guest instructions except the trap itself.
 *
 * Uses no libc; compiles warning-free with
 *   -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion
 *   -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wundef -Werror
 *   -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
 */
#include "bm_semihost.h"

#define SYS_OPEN 0x01
#define SYS_CLOSE 0x02
#define SYS_WRITE0 0x04
#define SYS_WRITE 0x05
#define SYS_READ 0x06
#define SYS_FLEN 0x0C
#define SYS_GET_CMDLINE 0x15
#define SYS_EXIT 0x18
#define SYS_EXIT_EXTENDED 0x20

#define ADP_STOPPED_APPLICATION_EXIT 0x20026u

/* Host handles of ":tt" for writing (stdout) and appending (stderr),
 * -1 until first use. */
static int32_t bm_stdout_handle = -1;
static int32_t bm_stderr_handle = -1;

int32_t bm_semihost_call(int32_t op, const void *arg)
{
    register int32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static uint32_t bm_word_of_ptr(const void *p)
{
    return (uint32_t)(uintptr_t)p;
}

static size_t bm_strlen(const char *s)
{
    size_t n = 0u;
    while (s[n] != '\0') {
        ++n;
        __asm__ volatile("" ::: "memory"); /* keep GCC from emitting strlen() */
    }
    return n;
}

void bm_debug_puts(const char *s)
{
    (void)bm_semihost_call(SYS_WRITE0, s);
}

int32_t bm_file_open(const char *path, int32_t mode)
{
    uint32_t block[3];
    block[0] = bm_word_of_ptr(path);
    block[1] = (uint32_t)mode;
    block[2] = (uint32_t)bm_strlen(path);
    return bm_semihost_call(SYS_OPEN, block);
}

int32_t bm_file_read(int32_t handle, void *buf, size_t len)
{
    uint32_t block[3];
    int32_t not_read;
    block[0] = (uint32_t)handle;
    block[1] = bm_word_of_ptr(buf);
    block[2] = (uint32_t)len;
    not_read = bm_semihost_call(SYS_READ, block);
    if (not_read < 0 || (uint32_t)not_read > (uint32_t)len) {
        return -1;
    }
    return (int32_t)((uint32_t)len - (uint32_t)not_read);
}

bool bm_file_write(int32_t handle, const void *buf, size_t len)
{
    uint32_t block[3];
    block[0] = (uint32_t)handle;
    block[1] = bm_word_of_ptr(buf);
    block[2] = (uint32_t)len;
    return bm_semihost_call(SYS_WRITE, block) == 0;
}

int32_t bm_file_length(int32_t handle)
{
    uint32_t block[1];
    block[0] = (uint32_t)handle;
    return bm_semihost_call(SYS_FLEN, block);
}

bool bm_file_close(int32_t handle)
{
    uint32_t block[1];
    block[0] = (uint32_t)handle;
    return bm_semihost_call(SYS_CLOSE, block) == 0;
}

/* Write to the ":tt" handle cached in *handle, opening it with `mode`. */
static bool bm_write_tt(int32_t *handle, int32_t mode, const void *buf, size_t len)
{
    if (*handle < 0) {
        *handle = bm_file_open(":tt", mode);
        if (*handle < 0) {
            return false;
        }
    }
    return bm_file_write(*handle, buf, len);
}

bool bm_write_stdout(const void *buf, size_t len)
{
    return bm_write_tt(&bm_stdout_handle, 4 /* "w" */, buf, len);
}

void bm_puts(const char *s)
{
    if (!bm_write_stdout(s, bm_strlen(s))) {
        bm_debug_puts(s);
    }
}

void bm_eputs(const char *s)
{
    if (!bm_write_tt(&bm_stderr_handle, 8 /* "a" */, s, bm_strlen(s))) {
        bm_debug_puts(s);
    }
}

void bm_put_hex32(uint32_t value)
{
    static const char digits[] = "0123456789abcdef";
    char text[9];
    uint32_t i;
    for (i = 0u; i < 8u; ++i) {
        text[7u - i] = digits[(value >> (4u * i)) & 0xFu];
    }
    text[8] = '\0';
    bm_puts(text);
}

void bm_put_u32(uint32_t value)
{
    char text[11];
    uint32_t pos = 10u;
    text[10] = '\0';
    do {
        --pos;
        text[pos] = (char)('0' + (int32_t)(value % 10u));
        value /= 10u;
    } while (value != 0u);
    bm_puts(&text[pos]);
}

uint32_t bm_f32_bits(float value)
{
    union {
        float f;
        uint32_t u;
    } pun;
    pun.f = value;
    return pun.u;
}

void bm_put_f32_bits(float value)
{
    bm_put_hex32(bm_f32_bits(value));
}

bool bm_get_cmdline(char *buf, size_t len)
{
    uint32_t block[2];
    if (len == 0u) {
        return false;
    }
    block[0] = bm_word_of_ptr(buf);
    block[1] = (uint32_t)len;
    if (bm_semihost_call(SYS_GET_CMDLINE, block) != 0) {
        buf[0] = '\0';
        return false;
    }
    return true;
}

bool bm_cmdline_word(const char *cmdline, uint32_t index, char *out, size_t len)
{
    uint32_t word = 0u;
    size_t n = 0u;
    const char *p = cmdline;
    if (len == 0u) {
        return false;
    }
    while (*p == ' ') {
        ++p;
    }
    while (*p != '\0' && word < index) {
        if (*p == ' ') {
            while (*p == ' ') {
                ++p;
            }
            ++word;
        } else {
            ++p;
        }
    }
    if (word != index || *p == '\0') {
        out[0] = '\0';
        return false;
    }
    while (p[n] != '\0' && p[n] != ' ') {
        if (n + 1u >= len) {
            out[0] = '\0';
            return false;
        }
        out[n] = p[n];
        ++n;
    }
    out[n] = '\0';
    return true;
}

void bm_exit(int32_t status)
{
    uint32_t block[2];
    block[0] = ADP_STOPPED_APPLICATION_EXIT;
    block[1] = (uint32_t)status;
    (void)bm_semihost_call(SYS_EXIT_EXTENDED, block);
    /* Fallback for hosts without SYS_EXIT_EXTENDED: status 0 or 1 only. */
    (void)bm_semihost_call(SYS_EXIT, (const void *)(uintptr_t)(
        status == 0 ? ADP_STOPPED_APPLICATION_EXIT : 0x20023u /* RunTimeErrorUnknown */));
    for (;;) {
        __asm__ volatile("wfi");
    }
}
