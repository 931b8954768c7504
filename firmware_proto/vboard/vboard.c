#include "vboard.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_io.h>
#include <sim_irq.h>
#include <sim_cycle_timers.h>
#include <avr_adc.h>
#include <avr_twi.h>
#include <avr_uart.h>
#include <avr_ioport.h>

/* avr_uart.h declares the receive FIFO type; its accessors come from this macro. */
DEFINE_FIFO(uint16_t, uart_fifo);

/* ATmega2560 data-space addresses (datasheet, register summary). */
#define REG_PORTA 0x22
#define REG_DDRA 0x21
#define REG_PORTC 0x28
#define REG_OCR4AL 0xA8
#define REG_OCR3AL 0x98
#define REG_UCSR0A 0xC0
#define REG_UCSR0B 0xC1
#define REG_UCSR0C 0xC2
#define REG_UBRR0L 0xC4
#define REG_UBRR0H 0xC5
#define UCSR0A_U2X0 0x02
#define UCSR0B_UCSZ02 0x04
#define UCSR0C_UPM0_MASK 0x30
#define UCSR0C_USBS0 0x08
#define REG_TWBR 0xB8
#define REG_TWSR 0xB9
#define REG_TWCR 0xBC
#define TWCR_TWINT 0x80
#define TWCR_TWSTA 0x20

#define MPU9250_ADDRESS_AD0_LOW 0x68
#define MPU9250_ADDRESS_AD0_HIGH 0x69
#define MPU9250_REG_ACCEL_XOUT_H 0x3B
#define MPU9250_REG_GYRO_ZOUT_L 0x48
#define MPU9250_REG_PWR_MGMT_1 0x6B
#define MPU9250_REG_WHO_AM_I 0x75
#define TCA9548A_ADDRESS 0x70

#define TWI_STATUS_MT_SLA_ACK 0x18
#define TWI_STATUS_MT_SLA_NACK 0x20
#define TWI_STATUS_MT_DATA_ACK 0x28
#define TWI_STATUS_MT_DATA_NACK 0x30

#define ADC_AVCC_MV 5000u

struct vboard {
    avr_t *avr;
    elf_firmware_t firmware;
    avr_twi_t *twi;
    avr_uart_t *uart0;
    avr_irq_t *twi_irq;
    avr_irq_t *uart_irq;
    avr_irq_t *adc_irq;
    int imu_select;

    /* analog potentiometer inputs (vboard_set_pot_analog): the level in 10-bit LSBs, and the
     * converter's noise drawn afresh at every conversion start (ADC_IRQ_OUT_TRIGGER) */
    double pot_level_lsb[VBOARD_POT_COUNT];
    uint8_t pot_analog[VBOARD_POT_COUNT];
    double adc_noise_lsb;
    uint64_t adc_noise_state;

    uint8_t imu_registers[VBOARD_IMU_COUNT][128];
    uint8_t imu_present[VBOARD_IMU_COUNT];
    uint8_t imu_pointer[VBOARD_IMU_COUNT];
    uint8_t selected_imus;     /* bit mask of IMUs addressed in this transaction */
    uint8_t pointer_written;   /* first written byte of a transaction sets the register pointer */
    uint8_t tca_addressed;
    uint8_t tca_channels;

    vboard_imu_read_callback_t imu_read_callback;
    void *imu_read_context;

    uint8_t twi_had_address;
    uint8_t twi_waiting;
    uint64_t twi_wait_start_cycle;
    uint8_t real_timing;       /* vboard_set_real_bus_timing */
    vboard_i2c_stats_t i2c;

    uint8_t to_device[VBOARD_UART_QUEUE_SIZE];
    size_t to_device_head, to_device_tail;
    uint8_t from_device[VBOARD_UART_QUEUE_SIZE];
    size_t from_device_head, from_device_tail;
    uint64_t from_device_dropped;
};

static size_t queue_used(size_t head, size_t tail) { return (head - tail) % VBOARD_UART_QUEUE_SIZE; }

/* simavr 1.6's raw sleep paces the simulation to the wall clock; the caller
 * owns pacing here (lockstep with the plant), so sleeping only advances cycles,
 * which avr_callback_run_raw already does. */
static void no_wall_clock_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

static int imu_visible_at(const vboard_t *board, int imu, uint8_t address7)
{
    if (!board->imu_present[imu]) {
        return 0;
    }
    if (board->imu_select == VBOARD_SELECT_TCA9548A) {
        return (board->tca_channels & (1u << imu)) && address7 == MPU9250_ADDRESS_AD0_LOW;
    }
    /* AD0 follows the PORTA output latch (driven when DDRA is set, pull-up otherwise). */
    int ad0_high = (board->avr->data[REG_PORTA] >> imu) & 1;
    return address7 == (ad0_high ? MPU9250_ADDRESS_AD0_HIGH : MPU9250_ADDRESS_AD0_LOW);
}

static int imu_register_writable(uint8_t reg)
{
    return reg != MPU9250_REG_WHO_AM_I && (reg < MPU9250_REG_ACCEL_XOUT_H || reg > MPU9250_REG_GYRO_ZOUT_L);
}

static void twi_reply(vboard_t *board, uint8_t message, uint8_t address, uint8_t data)
{
    avr_raise_irq(board->twi_irq + TWI_IRQ_INPUT, avr_twi_irq_msg(message, address, data));
}

/* The slaves: every message the master puts on the bus. */
static void twi_bus_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    vboard_t *board = param;
    avr_twi_msg_irq_t message;
    message.u.v = value;
    uint8_t kind = message.u.twi.msg;

    if (kind & TWI_COND_STOP) {
        board->i2c.stops++;
        board->selected_imus = 0;
        board->tca_addressed = 0;
    }
    if (kind & TWI_COND_START) {
        /* simavr signals the address byte of a (repeated) START with COND_START. */
        uint8_t address7 = message.u.twi.addr >> 1;
        int reading = message.u.twi.addr & 1;
        int answering = 0;
        board->i2c.starts++;
        board->i2c.address_bytes++;
        board->selected_imus = 0;
        board->tca_addressed = 0;
        board->pointer_written = 0;
        for (int imu = 0; imu < VBOARD_IMU_COUNT; imu++) {
            if (imu_visible_at(board, imu, address7)) {
                board->selected_imus |= (uint8_t)(1u << imu);
                answering++;
                if (reading && board->imu_pointer[imu] == MPU9250_REG_ACCEL_XOUT_H) {
                    board->i2c.imu_reads[imu]++;
                    if (board->imu_read_callback) {
                        board->imu_read_callback(board->imu_read_context, imu);
                    }
                }
            }
        }
        if (board->imu_select == VBOARD_SELECT_TCA9548A && address7 == TCA9548A_ADDRESS) {
            board->tca_addressed = 1;
            answering++;
        }
        if (answering > 1) {
            board->i2c.collisions++;
        }
        if (answering) {
            twi_reply(board, TWI_COND_ACK, message.u.twi.addr, 1);
        } else {
            board->i2c.address_nacks++;
        }
        return;
    }
    if (kind & TWI_COND_WRITE) {
        board->i2c.written_bytes++;
        uint8_t data = message.u.twi.data;
        if (board->tca_addressed) {
            board->tca_channels = data;
        }
        for (int imu = 0; imu < VBOARD_IMU_COUNT; imu++) {
            if (!(board->selected_imus & (1u << imu))) {
                continue;
            }
            if (!board->pointer_written) {
                board->imu_pointer[imu] = data & 0x7F;
            } else {
                uint8_t reg = board->imu_pointer[imu];
                if (imu_register_writable(reg)) {
                    board->imu_registers[imu][reg] = data;
                }
                board->imu_pointer[imu] = (reg + 1) & 0x7F;
            }
        }
        board->pointer_written = 1;
        if (board->selected_imus || board->tca_addressed) {
            twi_reply(board, TWI_COND_ACK, message.u.twi.addr, 1);
        }
    }
    if (kind & TWI_COND_READ) {
        board->i2c.read_bytes++;
        uint8_t data = 0xFF; /* the bus idles high; open drain slaves pull bits low */
        if (board->tca_addressed) {
            data = board->tca_channels;
        }
        for (int imu = 0; imu < VBOARD_IMU_COUNT; imu++) {
            if (board->selected_imus & (1u << imu)) {
                uint8_t reg = board->imu_pointer[imu];
                data &= board->imu_registers[imu][reg];
                board->imu_pointer[imu] = (reg + 1) & 0x7F;
            }
        }
        twi_reply(board, TWI_COND_READ, message.u.twi.addr, data);
    }
}

/* simavr 1.6 ignores TWBR and completes every TWI operation after a fixed 1 us bit. With
 * real timing on, the pending completion (simavr's cycle timer whose parameter is the TWI
 * module) is moved to the time the operation takes on a bus clocked as the firmware set it:
 * SCL = F_CPU / (16 + 2 TWBR 4^TWPS), 9 bits a byte, 1 bit a (repeated) START, as
 * hil.devices.virtual_board's I2C bus model counts them. */
static void stretch_twi_timer(vboard_t *board, uint8_t twcr)
{
    avr_t *avr = board->avr;
    avr_twi_t *twi = board->twi;
    uint32_t scl_cycles = 16u + 2u * (uint32_t)avr->data[REG_TWBR] * (1u << (2u * (avr->data[REG_TWSR] & 3u)));
    uint32_t bits = (twcr & TWCR_TWSTA) ? 1u : 9u;
    for (avr_cycle_timer_slot_p slot = avr->cycle_timers.timer; slot; slot = slot->next) {
        if (slot->param == twi) {
            avr_cycle_timer_t timer = slot->timer;
            avr_cycle_timer_cancel(avr, timer, twi);
            avr_cycle_timer_register(avr, (avr_cycle_count_t)bits * scl_cycles, timer, twi);
            return;
        }
    }
}

/* Runs after simavr's own TWCR handler (simavr chains handlers in registration order). */
static void twcr_write_hook(avr_t *avr, avr_io_addr_t addr, uint8_t value, void *param)
{
    (void)addr;
    vboard_t *board = param;
    avr_twi_t *twi = board->twi;
    /* Defect 1: TWINT is sticky in simavr 1.6, so writing 1 to it did not clear
     * it; on silicon writing 1 clears it and starts the next bus operation. */
    if (value & TWCR_TWINT) {
        avr->data[REG_TWCR] &= (uint8_t)~TWCR_TWINT;
    }
    /* Defect 2: after SLA+W simavr 1.6 reports 0x28/0x30 (data sent) instead of
     * 0x18/0x20 (SLA+W sent), because writing the address to TWDR looks like
     * a pending data byte. The status is still queued here, so correct it. */
    int has_address = (twi->state & TWI_COND_ADDR) != 0;
    if (!board->twi_had_address && has_address && !(twi->peer_addr & 1)) {
        if (twi->next_twstate == TWI_STATUS_MT_DATA_ACK) {
            twi->next_twstate = TWI_STATUS_MT_SLA_ACK;
        } else if (twi->next_twstate == TWI_STATUS_MT_DATA_NACK) {
            twi->next_twstate = TWI_STATUS_MT_SLA_NACK;
        }
    }
    board->twi_had_address = (uint8_t)has_address;
    if (twi->next_twstate && !board->twi_waiting) {
        board->twi_waiting = 1;
        board->twi_wait_start_cycle = avr->cycle;
        if (board->real_timing) {
            stretch_twi_timer(board, value);
        }
    }
}

/* Measures how long simavr made the firmware wait for each TWI operation, so the
 * caller can replace it with the real bus time at the firmware's 400 kHz (simavr 1.6
 * ignores TWBR and uses a fixed 1 us bit). */
static void twi_status_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    vboard_t *board = param;
    if (board->twi_waiting) {
        board->i2c.simulated_wait_cycles += board->avr->cycle - board->twi_wait_start_cycle;
        board->twi_waiting = 0;
    }
}

static void uart_output_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    vboard_t *board = param;
    size_t next = (board->from_device_head + 1) % VBOARD_UART_QUEUE_SIZE;
    if (next == board->from_device_tail) {
        board->from_device_dropped++;
        return;
    }
    board->from_device[board->from_device_head] = (uint8_t)value;
    board->from_device_head = next;
}

static avr_io_t *find_io(avr_t *avr, const char *kind, char name)
{
    for (avr_io_t *io = avr->io_port; io; io = io->next) {
        if (strcmp(io->kind, kind) != 0) {
            continue;
        }
        if (strcmp(kind, "uart") == 0 && ((avr_uart_t *)io)->name != name) {
            continue;
        }
        return io;
    }
    return NULL;
}

static void reset_imu(vboard_t *board, int imu)
{
    memset(board->imu_registers[imu], 0, sizeof board->imu_registers[imu]);
    board->imu_registers[imu][MPU9250_REG_WHO_AM_I] = 0x71;
    board->imu_registers[imu][MPU9250_REG_PWR_MGMT_1] = 0x01;
    board->imu_pointer[imu] = 0;
    board->imu_present[imu] = 1;
}

/* simavr's loader reports every section on stdout; keep warnings and errors only,
 * except the warning simavr 1.6 prints on every OCR4x / OCR3x write because it does not
 * model phase-correct PWM (the known defect the board works around by reading
 * OCR4A/B/C and OCR3A/B/C directly). */
static void quiet_logger(avr_t *avr, const int level, const char *format, va_list args)
{
    (void)avr;
    if (level <= LOG_WARNING && strstr(format, "UNSUPPORTED") == NULL) {
        vfprintf(stderr, format, args);
    }
}

static void adc_trigger_hook(struct avr_irq_t *irq, uint32_t value, void *param);

vboard_t *vboard_open(const char *elf_path, int imu_select, char *error, size_t error_len)
{
    avr_global_logger_set(quiet_logger);
    vboard_t *board = calloc(1, sizeof *board);
    if (!board) {
        snprintf(error, error_len, "out of memory");
        return NULL;
    }
    if (elf_read_firmware(elf_path, &board->firmware) != 0) {
        snprintf(error, error_len, "%s: cannot read AVR ELF firmware", elf_path);
        free(board);
        return NULL;
    }
    avr_t *avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        snprintf(error, error_len, "libsimavr has no atmega2560 core");
        free(board);
        return NULL;
    }
    avr_init(avr);
    avr->log = LOG_ERROR;
    avr_load_firmware(avr, &board->firmware);
    avr->frequency = 16000000;
    avr->vcc = avr->avcc = avr->aref = ADC_AVCC_MV;
    avr->sleep = no_wall_clock_sleep;
    board->avr = avr;
    board->imu_select = imu_select;

    board->twi = (avr_twi_t *)find_io(avr, "twi", 0);
    board->uart0 = (avr_uart_t *)find_io(avr, "uart", '0');
    if (!board->twi || !board->uart0) {
        snprintf(error, error_len, "libsimavr atmega2560 core lacks TWI or UART0");
        avr_terminate(avr);
        free(board);
        return NULL;
    }
    /* Defect: UART idle polling sleeps (and STDIO echoes bytes to stdout); clear
     * both flags on every UART. */
    for (char name = '0'; name <= '3'; name++) {
        uint32_t flags = 0;
        avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(name), &flags);
    }
    board->twi_irq = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), 0);
    board->uart_irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), 0);
    board->adc_irq = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, 0);
    avr_irq_register_notify(board->twi_irq + TWI_IRQ_OUTPUT, twi_bus_hook, board);
    avr_irq_register_notify(board->twi_irq + TWI_IRQ_STATUS, twi_status_hook, board);
    avr_irq_register_notify(board->uart_irq + UART_IRQ_OUTPUT, uart_output_hook, board);
    avr_irq_register_notify(board->adc_irq + ADC_IRQ_OUT_TRIGGER, adc_trigger_hook, board);
    avr_register_io_write(avr, REG_TWCR, twcr_write_hook, board);

    /* Board identification strap: A15 (PK7) tied to ground tells the firmware it
     * runs on the virtual board (INFO.device_kind 2). */
    avr_ioport_external_t strap = {.name = 'K', .mask = 1u << 7, .value = 0};
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('K'), &strap);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('K'), 7), 0);

    for (int imu = 0; imu < VBOARD_IMU_COUNT; imu++) {
        reset_imu(board, imu);
    }
    for (int channel = 0; channel < VBOARD_POT_COUNT; channel++) {
        vboard_set_pot_raw(board, channel, 0);
    }
    return board;
}

void vboard_close(vboard_t *board)
{
    if (!board) {
        return;
    }
    avr_terminate(board->avr);
    free(board);
}

/* simavr 1.6 times a UART frame as start + data + a parity bit + stop bits, parity or not:
 * 11 bit times for 8N1 instead of 10. With real timing on, the frame is as USART0's UCSR0B/C
 * configure it (UPM0 parity only when enabled), at the baud rate UBRR0 and U2X0 set. */
static void fix_uart0_frame_time(vboard_t *board)
{
    const uint8_t *data = board->avr->data;
    uint32_t ubrr = (uint32_t)data[REG_UBRR0L] | ((uint32_t)(data[REG_UBRR0H] & 0x0Fu) << 8);
    uint32_t cycles_per_bit = (ubrr + 1u) * ((data[REG_UCSR0A] & UCSR0A_U2X0) ? 8u : 16u);
    static const uint8_t data_bits[8] = {5, 6, 7, 8, 8, 8, 8, 9};
    uint8_t ucsz = (uint8_t)(((data[REG_UCSR0C] >> 1) & 3u) | ((data[REG_UCSR0B] & UCSR0B_UCSZ02) ? 4u : 0u));
    uint32_t bits = 1u + data_bits[ucsz] + ((data[REG_UCSR0C] & UCSR0C_UPM0_MASK) ? 1u : 0u) +
                    ((data[REG_UCSR0C] & UCSR0C_USBS0) ? 2u : 1u);
    board->uart0->cycles_per_byte = (avr_cycle_count_t)(cycles_per_bit * bits);
}

int vboard_run_cycles(vboard_t *board, uint64_t cycles)
{
    avr_t *avr = board->avr;
    avr_cycle_count_t end = avr->cycle + cycles;
    int state = avr->state;
    while (avr->cycle < end) {
        if (board->real_timing) {
            fix_uart0_frame_time(board); /* the firmware may have (re)configured the USART */
        }
        /* Keep simavr's 64-byte receive FIFO topped up; it delivers at the baud rate. */
        while (board->to_device_tail != board->to_device_head && !uart_fifo_isfull(&board->uart0->input)) {
            avr_raise_irq(board->uart_irq + UART_IRQ_INPUT, board->to_device[board->to_device_tail]);
            board->to_device_tail = (board->to_device_tail + 1) % VBOARD_UART_QUEUE_SIZE;
        }
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            break;
        }
    }
    return state;
}

uint64_t vboard_cycle(const vboard_t *board) { return board->avr->cycle; }

void vboard_set_real_bus_timing(vboard_t *board, int on) { board->real_timing = (uint8_t)(on != 0); }


uint32_t vboard_frequency_hz(const vboard_t *board) { return board->avr->frequency; }

size_t vboard_uart_read(vboard_t *board, uint8_t *out, size_t capacity)
{
    size_t n = 0;
    while (n < capacity && board->from_device_tail != board->from_device_head) {
        out[n++] = board->from_device[board->from_device_tail];
        board->from_device_tail = (board->from_device_tail + 1) % VBOARD_UART_QUEUE_SIZE;
    }
    return n;
}

size_t vboard_uart_write(vboard_t *board, const uint8_t *data, size_t len)
{
    size_t room = VBOARD_UART_QUEUE_SIZE - 1 - queue_used(board->to_device_head, board->to_device_tail);
    size_t n = len < room ? len : room;
    for (size_t i = 0; i < n; i++) {
        board->to_device[board->to_device_head] = data[i];
        board->to_device_head = (board->to_device_head + 1) % VBOARD_UART_QUEUE_SIZE;
    }
    return n;
}

uint64_t vboard_uart_dropped(const vboard_t *board) { return board->from_device_dropped; }

/* splitmix64: a seeded, platform-independent stream for the converter's noise */
static uint64_t next_random(uint64_t *state)
{
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform_open(uint64_t *state) { return ((double)(next_random(state) >> 11) + 0.5) / 9007199254740992.0; }

static void raise_pot_level(vboard_t *board, int channel)
{
    double lsb = board->pot_level_lsb[channel];
    if (board->adc_noise_lsb > 0.0) { /* Box-Muller: one normal deviate a conversion */
        double u1 = uniform_open(&board->adc_noise_state), u2 = uniform_open(&board->adc_noise_state);
        lsb += board->adc_noise_lsb * sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
    }
    /* simavr converts floor(mV * 1023 / AVCC): whole millivolts (0.2 LSB) nearest the level */
    double mv = floor(lsb * ADC_AVCC_MV / 1023.0 + 0.5);
    if (mv < 0.0) {
        mv = 0.0;
    } else if (mv > ADC_AVCC_MV) {
        mv = ADC_AVCC_MV;
    }
    avr_raise_irq(board->adc_irq + ADC_IRQ_ADC0 + channel, (uint32_t)mv);
}

static void adc_trigger_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    vboard_t *board = param;
    avr_adc_mux_t mux;
    memset(&mux, 0, sizeof mux);
    memcpy(&mux, &value, sizeof mux < sizeof value ? sizeof mux : sizeof value); /* the union simavr raises */
    if (mux.kind == ADC_MUX_SINGLE && mux.src < VBOARD_POT_COUNT && board->pot_analog[mux.src]) {
        raise_pot_level(board, (int)mux.src);
    }
}

void vboard_set_pot_analog(vboard_t *board, int channel, double level_lsb)
{
    if (channel < 0 || channel >= VBOARD_POT_COUNT || !isfinite(level_lsb)) {
        return;
    }
    board->pot_analog[channel] = 1;
    board->pot_level_lsb[channel] = level_lsb;
    raise_pot_level(board, channel);
}

void vboard_set_adc_noise(vboard_t *board, double rms_lsb, uint64_t seed)
{
    board->adc_noise_lsb = isfinite(rms_lsb) && rms_lsb > 0.0 ? rms_lsb : 0.0;
    board->adc_noise_state = seed;
}

void vboard_set_pot_raw(vboard_t *board, int channel, uint16_t raw)
{
    if (channel < 0 || channel >= VBOARD_POT_COUNT) {
        return;
    }
    board->pot_analog[channel] = 0;
    if (raw > 1023) {
        raw = 1023;
    }
    /* simavr converts mV * 1023 / AVCC and truncates; the ceiling makes it exact. */
    uint32_t millivolts = ((uint32_t)raw * ADC_AVCC_MV + 1022u) / 1023u;
    avr_raise_irq(board->adc_irq + ADC_IRQ_ADC0 + channel, millivolts);
}

void vboard_set_imu(vboard_t *board, int imu, const int16_t accel_gyro[6], int16_t temperature_raw)
{
    if (imu < 0 || imu >= VBOARD_IMU_COUNT) {
        return;
    }
    uint8_t *regs = &board->imu_registers[imu][MPU9250_REG_ACCEL_XOUT_H];
    int16_t words[7] = {accel_gyro[0], accel_gyro[1], accel_gyro[2], temperature_raw,
                        accel_gyro[3], accel_gyro[4], accel_gyro[5]};
    for (int i = 0; i < 7; i++) {
        regs[2 * i] = (uint8_t)((uint16_t)words[i] >> 8); /* big-endian, like the MPU-9250 */
        regs[2 * i + 1] = (uint8_t)((uint16_t)words[i] & 0xFF);
    }
}

void vboard_set_imu_read_callback(vboard_t *board, vboard_imu_read_callback_t callback, void *context)
{
    board->imu_read_callback = callback;
    board->imu_read_context = context;
}

void vboard_set_imu_present(vboard_t *board, int imu, int present)
{
    if (imu >= 0 && imu < VBOARD_IMU_COUNT) {
        board->imu_present[imu] = present ? 1 : 0;
    }
}

uint8_t vboard_imu_register(const vboard_t *board, int imu, uint8_t reg)
{
    if (imu < 0 || imu >= VBOARD_IMU_COUNT) {
        return 0;
    }
    return board->imu_registers[imu][reg & 0x7F];
}

void vboard_get_motors(const vboard_t *board, uint16_t duty[VBOARD_MOTOR_COUNT], uint8_t *direction_bits)
{
    const uint8_t *data = board->avr->data;
    /* motors 1-3 on Timer4, 4-6 on Timer3 (board_pins.h) */
    for (int i = 0; i < VBOARD_MOTOR_COUNT; i++) {
        int reg = i < 3 ? REG_OCR4AL + 2 * i : REG_OCR3AL + 2 * (i - 3);
        duty[i] = (uint16_t)(data[reg] | (data[reg + 1] << 8));
    }
    *direction_bits = data[REG_PORTC];
}

void vboard_get_i2c_stats(const vboard_t *board, vboard_i2c_stats_t *out) { *out = board->i2c; }

uint32_t vboard_pc(const vboard_t *board) { return board->avr->pc; }

uint8_t vboard_read_data(const vboard_t *board, uint16_t address)
{
    return address <= board->avr->ramend ? board->avr->data[address] : 0;
}
