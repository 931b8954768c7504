# The loop-closure solver's fast form as a host shared library, driven from Python through
# ctypes (hil/core/loops/fast.py); the same C99 source builds for the AVR firmware.
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -fPIC -Wall -Wextra -Wpedantic

LIB := libloops.so

.PHONY: all clean

all: $(LIB)

$(LIB): loop_solver.c loop_solver.h
	$(CC) $(CFLAGS) -shared -o $@ loop_solver.c -lm

clean:
	rm -f $(LIB)
