# The 6-UPS Newton-Raphson's fast form (hil/core/kinematics/stewart_6ups.py's
# `forward_nr_float`, which the emulator's plant calls per sample) as a host shared library,
# driven from Python through ctypes (hil/core/kinematics/_stewart_6ups_newton_c.py). -std=c99
# keeps every product and sum its own rounding (no contraction into FMAs), and no -march, so
# the doubles are the Python form's.
LIB := libnewton6.so
SRC := newton6
include ../host_library.mk
