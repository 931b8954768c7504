#include "twi.h"

#include <avr/io.h>
#include <util/twi.h>

/* SCL = F_CPU / (16 + 2 * TWBR * prescaler) = 16 MHz / (16 + 24) = 400 kHz; the paper
 * profile keeps the Arduino Wire library's default, TWI_FREQ 100 kHz: (16 MHz / 100 kHz - 16) / 2 = 72. */
#ifdef PROFILE_PAPER
#define TWI_BITRATE_REGISTER 72u
#else
#define TWI_BITRATE_REGISTER 12u
#endif
/* Each wait loop iteration is at least 5 cycles: 4000 iterations >= 1.25 ms,
 * more than 50 byte times at 400 kHz (13 at 100 kHz). */
#define TWI_WAIT_ITERATIONS 4000u

static uint32_t error_count;

static bool wait_for_twint(void)
{
    for (uint16_t i = 0; i < TWI_WAIT_ITERATIONS; i++) {
        if (TWCR & (1u << TWINT)) {
            return true;
        }
    }
    return false;
}

static bool command(uint8_t control, uint8_t expected_status)
{
    TWCR = (uint8_t)(control | (1u << TWINT) | (1u << TWEN));
    if (!wait_for_twint()) {
        return false;
    }
    return TW_STATUS == expected_status;
}

static bool start(uint8_t expected_status)
{
    return command((1u << TWSTA), expected_status);
}

static bool send(uint8_t byte, uint8_t expected_status)
{
    TWDR = byte;
    return command(0, expected_status);
}

static void stop(void)
{
    TWCR = (1u << TWINT) | (1u << TWEN) | (1u << TWSTO);
    /* The hardware clears TWSTO once the STOP is on the bus. */
    for (uint16_t i = 0; i < TWI_WAIT_ITERATIONS && (TWCR & (1u << TWSTO)); i++) {
    }
}

static bool fail(void)
{
    stop();
    error_count++;
    return false;
}

void twi_init(void)
{
    TWSR = 0; /* prescaler 1 */
    TWBR = TWI_BITRATE_REGISTER;
    TWCR = (1u << TWEN);
}

bool twi_write_byte(uint8_t address7, uint8_t value)
{
    if (!start(TW_START) || !send((uint8_t)(address7 << 1) | TW_WRITE, TW_MT_SLA_ACK) ||
        !send(value, TW_MT_DATA_ACK)) {
        return fail();
    }
    stop();
    return true;
}

bool twi_write_register(uint8_t address7, uint8_t reg, uint8_t value)
{
    if (!start(TW_START) || !send((uint8_t)(address7 << 1) | TW_WRITE, TW_MT_SLA_ACK) ||
        !send(reg, TW_MT_DATA_ACK) || !send(value, TW_MT_DATA_ACK)) {
        return fail();
    }
    stop();
    return true;
}

bool twi_read_registers(uint8_t address7, uint8_t reg, uint8_t *out, uint8_t len)
{
    if (len == 0) {
        return true;
    }
    if (!start(TW_START) || !send((uint8_t)(address7 << 1) | TW_WRITE, TW_MT_SLA_ACK) ||
        !send(reg, TW_MT_DATA_ACK) || !start(TW_REP_START) ||
        !send((uint8_t)(address7 << 1) | TW_READ, TW_MR_SLA_ACK)) {
        return fail();
    }
    for (uint8_t i = 0; i < len; i++) {
        bool last = (uint8_t)(i + 1u) == len;
        if (!command(last ? 0 : (1u << TWEA), last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK)) {
            return fail();
        }
        out[i] = TWDR;
    }
    stop();
    return true;
}

uint32_t twi_errors(void) { return error_count; }
