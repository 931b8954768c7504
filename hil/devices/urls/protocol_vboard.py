"""pyserial handler of vboard://RIG?elf=PATH&...: the firmware on the simavr virtual board behind a
real pty (see hil.devices.urls; the scheme picks the device)."""

from hil.devices.urls.protocol_emu import Serial  # noqa: F401 - pyserial looks up protocol_vboard.Serial
