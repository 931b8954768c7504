# The loop-closure solver's fast form as a host shared library, driven from Python through
# ctypes (hil/core/loops/fast.py); the same C99 source builds for the AVR firmware.
LIB := libloops.so
SRC := loop_solver
include ../host_library.mk
