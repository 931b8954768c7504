/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, not reflected, no final xor.
 * Check value: CRC of "123456789" is 0x29B1. Sent most significant byte first, so the
 * CRC over an intact frame including its CRC is 0. */
#ifndef PROTO_CRC_H
#define PROTO_CRC_H

#include <stddef.h>
#include <stdint.h>

#define PROTO_CRC_INIT 0xFFFFu

/* PROTO_CRC_TABLES 1 (default): table-driven; on the AVR one 512-byte byte-wise table in
 * flash, elsewhere slicing-by-8 with 4 KiB of tables. 0: no table (smallest; avr-libc's
 * assembly form on the AVR, a four-expression shift form elsewhere). */
#ifndef PROTO_CRC_TABLES
#define PROTO_CRC_TABLES 1
#endif

uint16_t proto_crc16_update(uint16_t crc, uint8_t byte);
uint16_t proto_crc16(uint16_t crc, const uint8_t *data, size_t len);

#endif /* PROTO_CRC_H */
