/* Frame encoder and streaming parser of the bench protocol (see PROTOCOL.md).
 *
 * Wire frame: COBS(header[4] payload[0..PROTO_MAX_PAYLOAD] crc16_be[2]) 0x00
 * header: msg id u8, flags u8, seq u16 little-endian.
 *
 * No dynamic memory: the parser is one caller-owned struct with a fixed buffer, and
 * frames are encoded in place in a caller buffer of PROTO_MAX_WIRE bytes. */
#ifndef PROTO_CODEC_H
#define PROTO_CODEC_H

#include <stddef.h>
#include <stdint.h>

#include "proto_messages.h"

#define PROTO_HEADER_SIZE 4u
#define PROTO_CRC_SIZE 2u
#define PROTO_MIN_RAW (PROTO_HEADER_SIZE + PROTO_CRC_SIZE)
#define PROTO_MAX_RAW (PROTO_HEADER_SIZE + PROTO_MAX_PAYLOAD + PROTO_CRC_SIZE)
#define PROTO_MAX_ENCODED (PROTO_MAX_RAW + 1u) /* one COBS code byte: PROTO_MAX_RAW < 254 */
#define PROTO_MAX_WIRE (PROTO_MAX_ENCODED + 1u) /* with the 0x00 delimiter */

/* Where the payload goes in a transmit buffer before proto_frame_finish(): after
 * the COBS code byte and the header. */
#define PROTO_FRAME_PAYLOAD(buf) ((buf) + 1u + PROTO_HEADER_SIZE)

/* Flags: bits 0-3 compatible (unknown ones are ignored), bits 4-7 incompatible (a
 * frame with an unknown one is dropped). Version 1.0 defines only ACK_REQUESTED. */
#define PROTO_FLAG_ACK_REQUESTED PROTO_FRAME_FLAGS_ACK_REQUESTED /* messages.toml, FrameFlags */
#define PROTO_FLAGS_INCOMPATIBLE PROTO_FRAME_FLAGS_INCOMPATIBLE

#if PROTO_MAX_RAW >= 254
#error "frames must stay below one COBS block"
#endif

/* Outcome of decoding one delimited frame; one counter each. */
typedef enum {
    PROTO_OK = 0,
    PROTO_ERR_OVERSIZE,
    PROTO_ERR_COBS,
    PROTO_ERR_LENGTH,
    PROTO_ERR_CRC,
    PROTO_ERR_INCOMPATIBLE,
    PROTO_ERR_UNKNOWN_ID
} proto_result_t;

typedef struct {
    uint32_t frames;
    uint32_t crc;
    uint32_t cobs;
    uint32_t length;
    uint32_t unknown_id;
    uint32_t oversize;
    uint32_t incompatible;
    uint32_t truncated;
    uint32_t bytes;
} proto_counters_t;

typedef struct {
    uint8_t msg_id;
    uint8_t flags;
    uint16_t seq;
    uint8_t payload_len;
    const uint8_t *payload; /* points into the parser's buffer: valid until the next feed */
} proto_frame_t;

typedef struct {
    uint8_t buf[PROTO_MAX_ENCODED];
    uint8_t len;
    uint8_t discarding; /* inside an oversize frame, already counted, until the next 0x00 */
    proto_counters_t counters;
} proto_parser_t;

/* Encoder. The caller has written payload_len bytes at PROTO_FRAME_PAYLOAD(buf) (e.g.
 * with a generated proto_<msg>_encode); buf has room for PROTO_MAX_WIRE bytes. Writes
 * the header, CRC, COBS and delimiter; returns the wire length, or 0 if payload_len
 * exceeds PROTO_MAX_PAYLOAD. */
size_t proto_frame_finish(uint8_t *buf, uint8_t msg_id, uint8_t flags, uint16_t seq, uint8_t payload_len);

/* Same from a separate payload; out has room for PROTO_MAX_WIRE bytes (or out_cap
 * smaller: returns 0 if the frame does not fit). */
size_t proto_encode_frame(uint8_t msg_id, uint8_t flags, uint16_t seq, const uint8_t *payload, uint8_t payload_len,
                          uint8_t *out, size_t out_cap);

/* Decodes one frame cut at delimiters (src holds no 0x00) into dst, which may be src
 * and has room for PROTO_MAX_ENCODED bytes; frame->payload points into dst. */
proto_result_t proto_decode_frame(const uint8_t *src, size_t len, uint8_t *dst, proto_frame_t *frame);

void proto_parser_init(proto_parser_t *p);

/* Feeds one received byte. Returns 1 when it completes a valid frame (then *frame is
 * filled), else 0. Never fails: errors are counted in p->counters. */
int proto_parser_feed(proto_parser_t *p, uint8_t byte, proto_frame_t *frame);

typedef void (*proto_frame_handler_t)(const proto_frame_t *frame, void *ctx);

/* Feeds a block of bytes, calling on_frame for every valid frame; same result as
 * feeding the bytes one by one. Returns the number of valid frames. */
size_t proto_parser_feed_block(proto_parser_t *p, const uint8_t *data, size_t len, proto_frame_handler_t on_frame,
                               void *ctx);

/* End of input: counts an unfinished frame as truncated and resets the buffer. */
void proto_parser_flush(proto_parser_t *p);

#endif /* PROTO_CODEC_H */
