#include "link_text.h"

#include <math.h>

#include "uart0.h"

static void put(uint8_t byte)
{
    /* HardwareSerial::write: wait while the 64-byte ring is full, the UDRE interrupt drains it */
    while ((uint16_t)(UART0_TX_BUFFER_SIZE - 1u - uart0_tx_free()) >= LINK_TEXT_TX_RING - 1u) {
    }
    uart0_write(&byte, 1u);
}

static void put_unsigned(uint32_t n)
{
    /* Print::printNumber: digits from the least significant, by division */
    char digits[10];
    uint8_t count = 0;
    do {
        digits[count++] = (char)('0' + n % 10u);
        n /= 10u;
    } while (n);
    while (count) {
        put((uint8_t)digits[--count]);
    }
}

void text_int(int32_t value)
{
    if (value < 0) {
        put('-');
        put_unsigned((uint32_t)0 - (uint32_t)value);
    } else {
        put_unsigned((uint32_t)value);
    }
}

void text_float(float value)
{
    /* Print::printFloat(value, 2): "nan", "inf", "ovf" for what it cannot print, rounding by
     * adding 0.005, the integer part, then each decimal by scaling the remainder by 10 */
    if (isnan(value)) {
        put('n'), put('a'), put('n');
        return;
    }
    if (isinf(value)) {
        put('i'), put('n'), put('f');
        return;
    }
    if (value > 4294967040.0f || value < -4294967040.0f) {
        put('o'), put('v'), put('f');
        return;
    }
    if (value < 0.0f) {
        put('-');
        value = -value;
    }
    float rounding = 0.5f;
    for (uint8_t i = 0; i < 2u; i++) {
        rounding /= 10.0f;
    }
    value += rounding;
    uint32_t integer = (uint32_t)value;
    float remainder = value - (float)integer;
    put_unsigned(integer);
    put('.');
    for (uint8_t i = 0; i < 2u; i++) {
        remainder *= 10.0f;
        uint8_t digit = (uint8_t)remainder;
        put((uint8_t)('0' + digit));
        remainder -= (float)digit;
    }
}

void text_separator(void) { put('\t'); }

void text_end_line(void)
{
    put('\r');
    put('\n');
}
