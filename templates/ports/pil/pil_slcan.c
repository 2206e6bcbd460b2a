/*
 * pil_slcan.c - slcan line parser and formatter (see pil_slcan.h).
 */
#include "pil_slcan.h"

/* Payload bytes of the CAN FD DLC codes 0..15. */
static const uint8_t pil_slcan_fd_len[16] = {0u, 1u, 2u, 3u, 4u, 5u, 6u, 7u,
                                             8u, 12u, 16u, 20u, 24u, 32u, 48u, 64u};

static const char pil_slcan_hex[16] = {'0', '1', '2', '3', '4', '5', '6', '7',
                                       '8', '9', 'A', 'B', 'C', 'D', 'E', 'F'};

void pil_slcan_init(pil_slcan_parser_t *parser)
{
    parser->used = 0u;
    parser->overflow = false;
}

/* Value of one hex digit, or -1. */
static int32_t pil_slcan_digit(char c)
{
    if (c >= '0' && c <= '9') {
        return (int32_t)(c - '0');
    }
    if (c >= 'A' && c <= 'F') {
        return (int32_t)(c - 'A') + 10;
    }
    if (c >= 'a' && c <= 'f') {
        return (int32_t)(c - 'a') + 10;
    }
    return -1;
}

/* `count` hex digits at text[0..count) into *value; false if one is not a digit. */
static bool pil_slcan_number(const char *text, uint32_t count, uint32_t *value)
{
    uint32_t v = 0u;
    uint32_t i;
    for (i = 0u; i < count; ++i) {
        const int32_t d = pil_slcan_digit(text[i]);
        if (d < 0) {
            return false;
        }
        v = (v << 4) | (uint32_t)d;
    }
    *value = v;
    return true;
}

/* Parse a complete frame line of `used` characters. */
static pil_slcan_line_t pil_slcan_parse_frame(const char *line, uint32_t used,
                                              pil_slcan_frame_t *frame)
{
    const char kind = line[0];
    const bool extended = kind == 'T' || kind == 'D' || kind == 'B';
    const bool fd = kind == 'd' || kind == 'D' || kind == 'b' || kind == 'B';
    const uint32_t id_digits = extended ? 8u : 3u;
    uint32_t id;
    uint32_t dlc;
    uint32_t len;
    uint32_t i;
    if (used < 2u + id_digits || !pil_slcan_number(&line[1], id_digits, &id)
        || !pil_slcan_number(&line[1u + id_digits], 1u, &dlc)) {
        return PIL_SLCAN_ERROR;
    }
    if (fd) {
        len = pil_slcan_fd_len[dlc];
    } else if (dlc <= 8u) {
        len = dlc;
    } else {
        return PIL_SLCAN_ERROR;
    }
    if ((extended && id > 0x1FFFFFFFu) || (!extended && id > 0x7FFu)
        || used != 2u + id_digits + 2u * len) {
        return PIL_SLCAN_ERROR;
    }
    for (i = 0u; i < len; ++i) {
        uint32_t byte;
        if (!pil_slcan_number(&line[2u + id_digits + 2u * i], 2u, &byte)) {
            return PIL_SLCAN_ERROR;
        }
        frame->data[i] = (uint8_t)byte;
    }
    frame->id = id;
    frame->flags = (uint8_t)((extended ? PIL_SLCAN_EXTENDED : 0u) | (fd ? PIL_SLCAN_FD : 0u));
    frame->len = (uint8_t)len;
    return PIL_SLCAN_FRAME;
}

pil_slcan_line_t pil_slcan_feed(pil_slcan_parser_t *parser, uint8_t ch,
                                pil_slcan_frame_t *frame)
{
    pil_slcan_line_t result;
    char kind;
    if (ch != (uint8_t)'\r' && ch != (uint8_t)'\n') {
        if (parser->used < PIL_SLCAN_MAX_LINE) {
            parser->line[parser->used] = (char)ch;
            ++parser->used;
        } else {
            parser->overflow = true;
        }
        return PIL_SLCAN_NONE;
    }
    kind = parser->used > 0u ? parser->line[0] : '\0';
    if (parser->overflow) {
        result = PIL_SLCAN_ERROR;
    } else if (kind == '\0' || kind == 'r' || kind == 'R') {
        result = PIL_SLCAN_IGNORED;
    } else if (kind == 't' || kind == 'T' || kind == 'd' || kind == 'D' || kind == 'b'
               || kind == 'B') {
        result = pil_slcan_parse_frame(parser->line, parser->used, frame);
    } else if (parser->used == 1u && (kind == 'O' || kind == 'L')) {
        result = PIL_SLCAN_OPEN;
    } else if (parser->used == 1u && kind == 'C') {
        result = PIL_SLCAN_CLOSE;
    } else if (parser->used == 1u && kind == 'V') {
        result = PIL_SLCAN_VERSION;
    } else {
        result = PIL_SLCAN_COMMAND;
    }
    pil_slcan_init(parser);
    return result;
}

/* DLC code of an FD payload length, or 16 when it is not one. */
static uint32_t pil_slcan_fd_dlc(uint32_t len)
{
    uint32_t dlc;
    for (dlc = 0u; dlc < 16u; ++dlc) {
        if (pil_slcan_fd_len[dlc] == len) {
            return dlc;
        }
    }
    return 16u;
}

uint32_t pil_slcan_format(const pil_slcan_frame_t *frame, char *out, uint32_t size)
{
    const bool extended = (frame->flags & PIL_SLCAN_EXTENDED) != 0u;
    const bool fd = (frame->flags & PIL_SLCAN_FD) != 0u;
    const uint32_t id_digits = extended ? 8u : 3u;
    const uint32_t dlc = fd ? pil_slcan_fd_dlc(frame->len) : frame->len;
    const uint32_t length = 3u + id_digits + 2u * frame->len;
    uint32_t pos = 0u;
    uint32_t i;
    if (dlc > (fd ? 15u : 8u) || length > size) {
        return 0u;
    }
    out[pos++] = fd ? (extended ? 'D' : 'd') : (extended ? 'T' : 't');
    for (i = id_digits; i > 0u; --i) {
        out[pos++] = pil_slcan_hex[(frame->id >> (4u * (i - 1u))) & 0xFu];
    }
    out[pos++] = pil_slcan_hex[dlc];
    for (i = 0u; i < frame->len; ++i) {
        out[pos++] = pil_slcan_hex[frame->data[i] >> 4];
        out[pos++] = pil_slcan_hex[frame->data[i] & 0xFu];
    }
    out[pos++] = '\r';
    return pos;
}
