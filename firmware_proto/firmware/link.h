/* The serial link: firmware_proto's C codec (COBS + CRC-16 frames) on UART0.
 * Every frame sent takes the next sequence number, also one that is skipped
 * because the transmit buffer is full, so the host sees the gap. */
#ifndef LINK_H
#define LINK_H

#include <stdbool.h>
#include <stdint.h>

#include "proto_codec.h"

/* Bytes on the wire for a payload of n bytes: header, CRC, one COBS code byte, delimiter. */
#define LINK_WIRE_SIZE(n) ((n) + PROTO_HEADER_SIZE + PROTO_CRC_SIZE + 2u)

typedef struct {
    uint32_t rx_crc_errors;
    uint32_t rx_framing_errors; /* COBS, length, oversize, unknown id, incompatible flags */
    uint32_t tx_frames_skipped;
} link_counters_t;

void link_init(void);
/* Parses received bytes; true with *frame filled when a valid frame completed.
 * frame->payload stays valid until the next call. */
bool link_poll(proto_frame_t *frame);
/* Frames and queues one message; false (and counted) if the TX buffer is full. */
bool link_send(uint8_t msg_id, const uint8_t *payload, uint8_t len);
/* Zero-copy form of link_send: encode the payload at link_payload(), then
 * link_finish frames and queues it. */
uint8_t *link_payload(void);
bool link_finish(uint8_t msg_id, uint8_t len);
link_counters_t link_counters(void);

#endif
