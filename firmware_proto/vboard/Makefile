# Virtual board: a shared library on Debian's libsimavr 1.6, driven from Python
# through ctypes (hil/devices/virtual_board.py).
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -fPIC -Wall -Wextra -D_DEFAULT_SOURCE -I/usr/include/simavr
LDLIBS := -lsimavr -lelf -lm

LIB := libvboard.so

.PHONY: all clean

all: $(LIB)

$(LIB): vboard.c vboard.h
	$(CC) $(CFLAGS) -shared -o $@ vboard.c $(LDLIBS)

clean:
	rm -f $(LIB)
