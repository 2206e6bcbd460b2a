/*
 * pil_slcan.h - slcan (Lawicel ASCII) CAN framing for the processor-in-the-loop port.
 *
 * The PIL image talks CAN over the emulated UART in the serial line protocol of
 * slcan adapters, as python-can's `slcan` interface speaks it: one line per frame
 * or command, each ended by CR (LF is accepted too):
 *   tIIILDD..   classic frame, 11-bit id (3 hex digits), L = length 0..8, L bytes
 *   TIIIIIIIILDD..  classic frame, 29-bit id (8 hex digits)
 *   dIIIL.. / DIIIIIIIIL..   CAN FD frame (L = DLC code 0..F in hex: 0..8, 12, 16,
 *               20, 24, 32, 48, 64 bytes); bIIIL.. / BIIIIIIIIL.. the same with
 *               bit-rate switch (received as FD frames)
 *   O / L       open the channel (L: listen only, taken as open), answered with CR
 *   C           close the channel, answered with CR
 *   V           version, answered with PIL_SLCAN_VERSION_LINE (after each boot the
 *               host asks until it gets it, then opens the channel: the answer shows
 *               that the board hears the host)
 *   other lines commands (Sn bit rate, Yn data bit rate, ...), answered
 *               with CR and otherwise ignored; the empty line python-can sends after
 *               `S6` is ignored; remote frames (r/R) are ignored.
 * The port forwards frames only while the channel is open, as an adapter does.
 * Hex digits are accepted in either case and sent in upper case. Frames are not
 * acknowledged (python-can does not read acknowledgements).
 *
 * Call context: pil_slcan_feed() from the UART receive interrupt (it only touches
 * the parser it is given), pil_slcan_format() from any context. No libc, no heap,
 * C99; warning-free under the strict flags of the bare-metal runtime.
 */
#ifndef PIL_SLCAN_H
#define PIL_SLCAN_H

#include <stdbool.h>
#include <stdint.h>

/* Largest payload (CAN FD), bytes. */
#define PIL_SLCAN_MAX_LEN 64u

/* Longest line without its CR: D + 8 id digits + DLC + 2 * 64 data digits. */
#define PIL_SLCAN_MAX_LINE 138u

/* pil_slcan_frame_t.flags bits (the values of the generated <name>_port.h). */
#define PIL_SLCAN_EXTENDED 0x01u /* 29-bit identifier */
#define PIL_SLCAN_FD 0x02u       /* CAN FD frame */

/* Answer to V (hardware 01, software 01): the host's proof that the board hears it. */
#define PIL_SLCAN_VERSION_LINE "V0101\r"
#define PIL_SLCAN_VERSION_LENGTH 6u

/* One CAN frame as carried by a line. */
typedef struct {
    uint32_t id;                      /* identifier */
    uint8_t flags;                    /* PIL_SLCAN_EXTENDED | PIL_SLCAN_FD */
    uint8_t len;                      /* payload length in bytes */
    uint8_t data[PIL_SLCAN_MAX_LEN];  /* payload */
} pil_slcan_frame_t;

/* What a completed line was. */
typedef enum {
    PIL_SLCAN_NONE = 0,     /* line not complete yet */
    PIL_SLCAN_FRAME = 1,    /* a data frame, in *frame */
    PIL_SLCAN_COMMAND = 2,  /* a command: answer with CR */
    PIL_SLCAN_IGNORED = 3,  /* an empty line or a remote frame: no answer */
    PIL_SLCAN_ERROR = 4,    /* a malformed frame line or an overlong line: ignored */
    PIL_SLCAN_OPEN = 5,     /* O or L: open the channel, answer with CR */
    PIL_SLCAN_CLOSE = 6,    /* C: close the channel, answer with CR */
    PIL_SLCAN_VERSION = 7   /* V: answer with PIL_SLCAN_VERSION_LINE */
} pil_slcan_line_t;

/* Line assembly state of one receive direction. */
typedef struct {
    char line[PIL_SLCAN_MAX_LINE];
    uint32_t used;      /* characters in line */
    bool overflow;      /* the current line is longer than PIL_SLCAN_MAX_LINE */
} pil_slcan_parser_t;

/* Empty the parser (at start-up). */
void pil_slcan_init(pil_slcan_parser_t *parser);

/* Take one received character. At the end of a line, returns what it was and, for
 * PIL_SLCAN_FRAME, stores the frame in *frame; otherwise PIL_SLCAN_NONE. */
pil_slcan_line_t pil_slcan_feed(pil_slcan_parser_t *parser, uint8_t ch,
                                pil_slcan_frame_t *frame);

/* Write the line of `frame` (CR included) into out[0..size); returns its length in
 * characters, or 0 when it does not fit or the length is not a CAN (FD) length. */
uint32_t pil_slcan_format(const pil_slcan_frame_t *frame, char *out, uint32_t size);

#endif /* PIL_SLCAN_H */
