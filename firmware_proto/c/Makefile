# C codec of the bench protocol.
#   make        host test programs (gcc, -Werror) and the ATmega2560 size check (avr-gcc)
#   make host   host programs only
#   make avr    ATmega2560 build; prints the codec's flash and static RAM use
#   make avr-bench  the ATmega2560 cycle-count program (run under simavr)
#   make clean
CC ?= gcc
AVR_CC ?= avr-gcc
AVR_SIZE ?= avr-size
MCU ?= atmega2560
BUILD := build

CODEC_SRC := proto_crc.c proto_cobs.c proto_codec.c
CODEC_HDR := proto_crc.h proto_cobs.h proto_codec.h proto_messages.h
HOST_CFLAGS := -std=c99 -Wall -Wextra -Werror -O2 -D_POSIX_C_SOURCE=200809L
AVR_CFLAGS := -std=c99 -Wall -Wextra -Werror -Os -mmcu=$(MCU) -ffunction-sections -fdata-sections
AVR_LDFLAGS := -Wl,--gc-sections

# Budget for the codec on the device (flash bytes, static RAM bytes).
FLASH_BUDGET := 4096
RAM_BUDGET := 512

HOST_PROGRAMS := $(BUILD)/host/proto_tool $(BUILD)/host/proto_tool_avrcrc $(BUILD)/host/proto_fuzz \
                 $(BUILD)/host/proto_bench $(BUILD)/host/proto_fuzz_asan

.PHONY: all host avr avr-if-available avr-bench clean
all: host avr-if-available

# Without avr-gcc (a machine set up without root) the host programs still build; the
# size check then says why it did not run, and the firmware-marked test fails on it.
avr-if-available:
	@if command -v $(AVR_CC) >/dev/null 2>&1; then $(MAKE) --no-print-directory avr; \
	 else echo "codec on $(MCU): size check skipped, $(AVR_CC) not installed"; fi

host: $(HOST_PROGRAMS)

$(BUILD)/host/%: host/%.c $(CODEC_SRC) $(CODEC_HDR) host/proto_messages_flat.h
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -o $@ $< $(CODEC_SRC) -lm

# The tool again with the AVR's table-free CRC, so the tests check that form on the host.
$(BUILD)/host/proto_tool_avrcrc: host/proto_tool.c $(CODEC_SRC) $(CODEC_HDR) host/proto_messages_flat.h
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -DPROTO_CRC_TABLES=0 -o $@ $< $(CODEC_SRC) -lm

# The fuzz harness again under AddressSanitizer and UBSan: out-of-bounds access or
# undefined behaviour on any mutated input aborts the run.
$(BUILD)/host/proto_fuzz_asan: host/proto_fuzz.c $(CODEC_SRC) $(CODEC_HDR) host/proto_messages_flat.h
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -o $@ $< $(CODEC_SRC) -lm

$(BUILD)/avr/probe.elf: avr/size_probe.c $(CODEC_SRC) $(CODEC_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ avr/size_probe.c $(CODEC_SRC)

$(BUILD)/avr/baseline.elf: avr/size_probe.c
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -DPROBE_BASELINE $(AVR_LDFLAGS) -o $@ avr/size_probe.c

# Cycle counts of the codec on the AVR, run under simavr by `hil bench proto`.
avr-bench: $(BUILD)/avr/cycle_bench.elf
$(BUILD)/avr/cycle_bench.elf: avr/cycle_bench.c $(CODEC_SRC) $(CODEC_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ avr/cycle_bench.c $(CODEC_SRC)

# avr-size -A: flash = .text + .data (initialised data is stored in flash), RAM = .data + .bss.
avr: $(BUILD)/avr/probe.elf $(BUILD)/avr/baseline.elf
	@$(AVR_SIZE) --format=avr --mcu=$(MCU) $(BUILD)/avr/probe.elf | grep -E 'Program|Data'
	@flash() { $(AVR_SIZE) -A $$1 | awk '$$1==".text"||$$1==".data"{s+=$$2} END{print s+0}'; }; \
	 ram() { $(AVR_SIZE) -A $$1 | awk '$$1==".data"||$$1==".bss"{s+=$$2} END{print s+0}'; }; \
	 f=$$(( $$(flash $(BUILD)/avr/probe.elf) - $$(flash $(BUILD)/avr/baseline.elf) )); \
	 r=$$(( $$(ram $(BUILD)/avr/probe.elf) - $$(ram $(BUILD)/avr/baseline.elf) )); \
	 echo "codec on $(MCU): flash $$f B (budget $(FLASH_BUDGET)), static RAM $$r B (budget $(RAM_BUDGET))"; \
	 test $$f -le $(FLASH_BUDGET) && test $$r -le $(RAM_BUDGET)

clean:
	rm -rf $(BUILD)
