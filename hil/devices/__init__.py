"""The devices behind a port: the Python emulator, the simavr virtual board, and the pyserial URL handlers (emu://, vboard://) that open them."""
