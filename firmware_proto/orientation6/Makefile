# The 6-UPS orientation-based direct kinematics' fast form (hil/core/kinematics/
# _stewart_6ups_orientation.py's `orientation_sets_float`) as a host shared library, driven from
# Python through ctypes (hil/core/kinematics/_stewart_6ups_orientation_c.py). -std=c99 keeps
# every product and sum its own rounding (no contraction into FMAs), and no -march, so the floats
# are the Python form's.
LIB := liborientation6.so
SRC := orientation6
include ../host_library.mk
