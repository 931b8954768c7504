# The 6-UPS homotopy's path tracker (fast form of hil/core/kinematics/stewart_6ups_modes.py's
# `_track`) as a host shared library, driven from Python through ctypes
# (hil/core/kinematics/stewart_6ups_modes_fast.py).
# Built where it runs (make build), so -march=native: the vectorised products of the system
# take a fifth off the tracking time, fused multiply-adds (-ffp-contract=fast, which -std=c99
# turns off) a tenth more. Complex products without C99's inf/NaN recovery
# (-fcx-limited-range) are the reference's numpy ones; a non-finite step is still caught.
CFLAGS ?= -O3 -march=native
EXTRA_CFLAGS := -fcx-limited-range -ffp-contract=fast
LIB := libhomotopy.so
SRC := path_tracker
include ../host_library.mk
