"""pyserial handler of vboard://RIG?elf=PATH&...: the firmware on the simavr virtual board behind a
real pty (see hil.urls; the scheme picks the device)."""

from hil.urls.protocol_emu import Serial  # noqa: F401 - pyserial looks up protocol_vboard.Serial
