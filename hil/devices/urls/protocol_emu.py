"""pyserial handler of emu://RIG?...: the device emulator behind a real pty (see hil.devices.urls)."""

from __future__ import annotations

import serial

from hil.devices.urls.devices import open_link


class Serial(serial.Serial):
    """A serial port on the pty of an in-process device. The device's clock starts with the first
    byte the host writes (the handshake), so fault times count from there, as on a bench that is
    powered up when the host connects; closing the port stops the device."""

    link = None

    def open(self):
        link = open_link(self._port)
        self.portstr = link.path
        try:
            super().open()
        except BaseException:
            link.close()
            raise
        self.link = link

    def write(self, data):
        if self.link is not None and not self.link.started:
            self.link.start()
        return super().write(data)

    def close(self):
        try:
            super().close()
        finally:
            if self.link is not None:
                self.link.stop()
