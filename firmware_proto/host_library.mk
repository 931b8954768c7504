# One C99 module as a host shared library that Python drives through ctypes (the fast forms
# beside the numpy references: loops/, homotopy/, orientation6/, newton6/, rs3dk/, rs3motion/). A module's Makefile
# sets LIB (the library) and SRC (the module: SRC.c, SRC.h), optionally CFLAGS (default -O2)
# and EXTRA_CFLAGS (flags that must follow -std=c99), then includes this file.
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -fPIC -Wall -Wextra -Wpedantic $(EXTRA_CFLAGS)

.PHONY: all clean

all: $(LIB)

$(LIB): $(SRC).c $(SRC).h $(lastword $(MAKEFILE_LIST))
	$(CC) $(CFLAGS) -shared -o $@ $(SRC).c -lm

clean:
	rm -f $(LIB)
