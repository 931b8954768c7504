/* Polled TWI (I2C) master at 400 kHz with bounded waits: a missing or stuck
 * slave costs a timeout and an error count, never a hang. */
#ifndef TWI_H
#define TWI_H

#include <stdbool.h>
#include <stdint.h>

void twi_init(void);
/* Writes one register: START, SLA+W, reg, value, STOP. */
bool twi_write_register(uint8_t address7, uint8_t reg, uint8_t value);
/* Writes one raw byte (e.g. a TCA9548A channel mask): START, SLA+W, byte, STOP. */
bool twi_write_byte(uint8_t address7, uint8_t value);
/* Burst read with register auto-increment: START, SLA+W, reg, REPSTART, SLA+R,
 * len bytes (ACK all but the last), STOP. */
bool twi_read_registers(uint8_t address7, uint8_t reg, uint8_t *out, uint8_t len);
/* Failed transactions since boot. */
uint32_t twi_errors(void);

#endif
