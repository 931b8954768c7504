/* COBS (Consistent Overhead Byte Stuffing) for blocks shorter than 254 bytes.
 *
 * Every frame of the protocol is shorter than 254 bytes before stuffing, so COBS adds
 * exactly one byte and data bytes keep their positions: encoding works in place and
 * decoding may, so neither needs a second buffer. Hand-written because the C library
 * has none and these two loops are smaller than any dependency. */
#ifndef PROTO_COBS_H
#define PROTO_COBS_H

#include <stddef.h>
#include <stdint.h>

#define PROTO_COBS_MAX_IN 253u

/* buf[1..len] holds the data; on return buf[0..len] holds its COBS encoding (no zero
 * byte). Returns len + 1, or 0 if len > PROTO_COBS_MAX_IN. */
size_t proto_cobs_encode_in_place(uint8_t *buf, size_t len);

/* Decodes src[0..len-1] (one frame without its delimiter) into dst, which may be src
 * itself (decoding never writes ahead of where it reads) and has room for len bytes.
 * Returns the decoded length, or -1 if the code bytes do not describe the block
 * exactly (a code byte of 0 or pointing past the end). src must hold no 0x00 byte,
 * which a frame cut at delimiters never does; on such input this accepts exactly what
 * the reference decoder accepts, 0xFF codes included. */
int proto_cobs_decode(const uint8_t *src, size_t len, uint8_t *dst);

#endif /* PROTO_COBS_H */
