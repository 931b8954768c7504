# The 3-RPS / 3-RRS all-solutions direct kinematics' fast form as a host shared library, driven
# from Python through ctypes (hil/core/kinematics/_rs3_forward_c.py).
LIB := librs3dk.so
SRC := rs3_dk
include ../host_library.mk
