/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, not reflected, no final xor.
 * Check value: CRC of "123456789" is 0x29B1. Sent most significant byte first, so the
 * CRC over an intact frame including its CRC is 0. */
#ifndef PROTO_CRC_H
#define PROTO_CRC_H

#include <stddef.h>
#include <stdint.h>

#define PROTO_CRC_INIT 0xFFFFu

/* PROTO_CRC_TABLES 1: slicing-by-8 with 4 KiB of tables (fast on a PC);
 * 0: a table-free shift form (small, for the AVR). Defaults by target. */
#ifndef PROTO_CRC_TABLES
#if defined(__AVR__)
#define PROTO_CRC_TABLES 0
#else
#define PROTO_CRC_TABLES 1
#endif
#endif

uint16_t proto_crc16_update(uint16_t crc, uint8_t byte);
uint16_t proto_crc16(uint16_t crc, const uint8_t *data, size_t len);

#endif /* PROTO_CRC_H */
