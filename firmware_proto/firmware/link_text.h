/* The paper profile's sample output (make PROFILE=paper, -DPROFILE_PAPER): each sample is one
 * line of text, as the paper's Arduino sketch printed it for the Arduino IDE's serial plotter
 * (Serial.print of each value, Serial.println of the last), at 115200 baud (uart0.h). The
 * values are those of Table 2's "displayed data" column (docs/firmware.md, "Paper profile"):
 *   rows 1, 3   the lengths (mm) and dt (us)                          3 + 1 = 4
 *   rows 2, 4   per IMU accelerometer x, y, z (g) and gyroscope z (deg/s) 4 x 4 = 16
 *   rows 5a-5c  the body angles (deg) and dt (us)                     4 + 1 = 5
 *   rows 6, 7   the pose x, y (mm), gamma (deg) and dt (us)           3 + 1 = 4
 * separated by tabs, the line ended by CR LF. Floats with two decimals and integers are
 * formatted as Arduino's Print class does (digit by digit, floats by repeated scaling), and a
 * byte waits for room in a 64-byte transmit ring as HardwareSerial::write does: the printing
 * costs the CPU and the link what the sketch's did. The control protocol stays binary. */
#ifndef LINK_TEXT_H
#define LINK_TEXT_H

#include <stdint.h>

/* Arduino's SERIAL_TX_BUFFER_SIZE: a ring of 64 holds 63 bytes */
#define LINK_TEXT_TX_RING 64u

void text_int(int32_t value);
void text_float(float value); /* two decimals, as Serial.print(float) */
void text_separator(void);    /* between values: a tab */
void text_end_line(void);     /* after the last value: CR LF, as println */

#endif
