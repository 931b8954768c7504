# The 3-RPS / 3-RRS constrained motion and force model's fast form as a host shared library,
# driven from Python through ctypes (hil/core/kinematics/_rs3_motion_c.py).
LIB := librs3motion.so
SRC := rs3_motion
include ../host_library.mk
