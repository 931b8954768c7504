# Bench firmware for the Arduino Mega 2560 (ATmega2560, 16 MHz), avr-gcc + avr-libc.
#   make             build/firmware.elf + .hex (AD0 select lines) and
#                    build/firmware-tca9548a.elf + .hex (TCA9548A mux), sizes checked
#   make RIG=stewart_6ups_bench   the same images for another rig of rigs/, in build/RIG/, from
#                    its generated rig_config.h (gen_rig_config.py, run with PYTHON)
#   make rigs        those of every rig in RIGS (plain `make` builds them too)
#   make PROFILE=paper  the paper profile (docs/firmware.md): the same sources built as the paper's
#                    sketch ran (100 kHz I2C, text lines at 115200 baud, NR with exactly 3
#                    iterations, float lengths), in build/paper/ (plain `make` builds it too)
#   make flash PORT=/dev/ttyACM0 [VARIANT=firmware-tca9548a] [RIG=...]
#   make clean
MCU := atmega2560
F_CPU := 16000000UL
CC := avr-gcc
OBJCOPY := avr-objcopy
SIZE := avr-size
PROTO_DIR := ../c
BUILD := build
# Budget: 32 KiB of the 256 KiB flash, 4 KiB of the 8 KiB SRAM (data + bss).
FLASH_BUDGET := 32768
RAM_BUDGET := 4096
# The 6-UPS's on-board estimators (estimators_6ups.c: fourteen angles, the orientation-based
# pose with its secular solve and second branch, a 6x6 Newton system) are ~20 KiB of software
# float calls, the same at -Os: a rig whose generated header selects them gets 48 KiB, still
# under a fifth of the flash (size-check runs in a sub-make, after the header exists).
FLASH_BUDGET_6UPS := 49152

SOURCES := main.c clock.c uart0.c twi.c imu.c pots.c motors.c filters.c estimators.c estimators_6ups.c link.c link_text.c \
	$(PROTO_DIR)/proto_codec.c $(PROTO_DIR)/proto_cobs.c $(PROTO_DIR)/proto_crc.c
HEADERS := $(wildcard *.h) $(wildcard $(PROTO_DIR)/*.h)
CFLAGS := -std=c99 -mmcu=$(MCU) -DF_CPU=$(F_CPU) -O2 -flto -g -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -I. -I$(PROTO_DIR)
LDFLAGS := -mmcu=$(MCU) -O2 -flto -Wl,--gc-sections
LDLIBS := -lm

# Build profile: fast (the default, build/[RIG/]) or paper (build/[RIG/]paper/, -DPROFILE_PAPER).
PROFILE ?= fast
ifeq ($(filter $(PROFILE),fast paper),)
$(error PROFILE must be fast or paper, not $(PROFILE))
endif

# Another rig: its header is generated into build/RIG/ and replaces the committed (planar)
# one through -DRIG_CONFIG (rig_config.h includes it).
.DEFAULT_GOAL := all
RIG ?=
# the project's venv (numpy, the rig parser) when there is one
PYTHON ?= $(firstword $(wildcard $(abspath ../../.venv/bin/python)) python3)
# the shipped rigs of other kinds, built beside the committed (planar) configuration
RIGS ?= stewart_6ups_bench rps3_bench rrs3_bench tripod_gimbal tripod_gimbal_eq15
ifneq ($(RIG),)
BUILD := build/$(RIG)
RIG_HEADER := $(BUILD)/rig_config.h
# the 6-UPS's orientation-based pose and the 3-RPS / 3-RRS estimators (empty for other kinds;
# an extra unit would move the committed planar image's code around under LTO, so only rig
# builds take them)
SOURCES += estimators_6ups_pose.c estimators_rs3.c
# a loop file's direct kinematics (estimators_loops.c) only where the rig's header selects it, so
# the other kinds' images stay byte-identical: the list is made from the header and read back
# (make restarts once it is remade)
RIG_SOURCES := $(BUILD)/rig_sources.mk
-include $(RIG_SOURCES)
$(RIG_SOURCES): $(RIG_HEADER)
	@if grep -q 'define RIG_ONBOARD_KIND_LOOPS' $<; then echo 'SOURCES += estimators_loops.c' > $@; else : > $@; fi
ifneq ($(shell grep -s -l 'define RIG_ONBOARD_KIND_6UPS' $(RIG_HEADER)),)
FLASH_BUDGET := $(FLASH_BUDGET_6UPS)
endif
CFLAGS += -DRIG_CONFIG='"$(abspath $(RIG_HEADER))"'
HEADERS += $(RIG_HEADER)
$(RIG_HEADER): gen_rig_config.py gen_common.py gen_onboard_6ups.py gen_onboard_rs3.py gen_onboard_loops.py ../../rigs/$(RIG).toml
	@mkdir -p $(dir $@)
	$(PYTHON) gen_rig_config.py --rig $(RIG) --out $@
endif
ifeq ($(PROFILE),paper)
BUILD := $(BUILD)/paper
CFLAGS += -DPROFILE_PAPER
endif

PORT ?= /dev/ttyACM0
VARIANT ?= firmware

.PHONY: all clean flash rigs paper

all: $(BUILD)/firmware.hex $(BUILD)/firmware-tca9548a.hex
# The other rigs' headers need the project's Python (numpy, the rig parser); without it (a fresh
# clone before `make venv`) plain `make` builds the committed configuration only, as before.
ifeq ($(RIG)$(filter paper,$(PROFILE)),)
all: paper
ifneq ($(shell $(PYTHON) -c 'import numpy, tomllib' 2>/dev/null && echo ok),)
all: rigs
else
all:
	@echo "note: $(PYTHON) lacks numpy: the images of $(RIGS) are not built (make venv, then make rigs)"
endif
endif

paper:
	@$(MAKE) --no-print-directory PROFILE=paper

rigs:
	@for r in $(RIGS); do $(MAKE) --no-print-directory RIG=$$r || exit 1; done

$(BUILD):
	mkdir -p $@

$(BUILD)/firmware.elf: $(SOURCES) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) $(LDFLAGS) -o $@ $(SOURCES) $(LDLIBS)
	@$(MAKE) --no-print-directory size-check ELF=$@

$(BUILD)/firmware-tca9548a.elf: $(SOURCES) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) -DIMU_SELECT_TCA9548A $(LDFLAGS) -o $@ $(SOURCES) $(LDLIBS)
	@$(MAKE) --no-print-directory size-check ELF=$@

%.hex: %.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# Prints flash and RAM use and fails the build over budget.
.PHONY: size-check
size-check:
	@$(SIZE) -A $(ELF) | awk -v elf=$(ELF) -v fb=$(FLASH_BUDGET) -v rb=$(RAM_BUDGET) \
	  '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} \
	   END{flash=t+d; ram=d+b; \
	       printf "%s: flash %d B of %d B budget, RAM %d B (data %d + bss %d) of %d B budget\n", elf, flash, fb, ram, d, b, rb; \
	       if (flash>fb || ram>rb) {print "over budget"; exit 1}}'

flash: $(BUILD)/$(VARIANT).hex
	avrdude -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
