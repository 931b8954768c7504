/* Interrupt-driven USART0 at 1 Mbaud (U2X, UBRR = 1 at 16 MHz), 8N1; the paper profile
 * (PROFILE_PAPER) at Serial.begin(115200)'s 117647 baud (U2X, UBRR = 16). */
#ifndef UART0_H
#define UART0_H

#include <stdbool.h>
#include <stdint.h>

#define UART0_RX_BUFFER_SIZE 256u
/* 256 bytes: 8-bit indices keep the per-byte UDRE interrupt short (at 1 Mbaud it
 * fires every 160 cycles); holds a SAMPLE and an ONBOARD frame with room to spare. */
#define UART0_TX_BUFFER_SIZE 256u

void uart0_init(void);
/* Next received byte into *byte; false when none is waiting. */
bool uart0_read(uint8_t *byte);
/* Free room in the transmit buffer, in bytes. */
uint16_t uart0_tx_free(void);
/* Queues len bytes for transmission; all or nothing (false if they do not fit). */
bool uart0_write(const uint8_t *data, uint16_t len);
/* Receiver hardware errors (frame errors, data overruns, software buffer full). */
uint32_t uart0_rx_errors(void);

#endif
