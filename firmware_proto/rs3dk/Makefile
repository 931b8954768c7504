# The 3-RPS / 3-RRS all-solutions direct kinematics' fast form as a host shared library, driven
# from Python through ctypes (hil/core/kinematics/_rs3_forward_c.py).
CC ?= cc
CFLAGS ?= -O2
CFLAGS += -std=c99 -fPIC -Wall -Wextra -Wpedantic

LIB := librs3dk.so

.PHONY: all clean

all: $(LIB)

# built beside and renamed into place: a process that has the old library loaded keeps its copy
$(LIB): rs3_dk.c rs3_dk.h
	$(CC) $(CFLAGS) -shared -o $@.tmp rs3_dk.c -lm && mv -f $@.tmp $@

clean:
	rm -f $(LIB)
