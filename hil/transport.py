"""Serial transport: a port path or any pyserial URL, behind one small interface.

`open_transport("/dev/ttyACM0")`, `open_transport("/tmp/hil-emu")` (a pty or its symlink) and
`open_transport("socket://127.0.0.1:5000")` or `"loop://"` all give a `Transport`, so the device
client never knows what sits behind the port (pyserial's `serial_for_url` picks it).
"""

from __future__ import annotations

import threading

import serial

from hil.errors import HilError

DEFAULT_BAUD = 1_000_000  # the firmware's UART rate; ignored by ptys and sockets


class TransportError(HilError):
    """The port cannot be opened, or it went away."""


class Transport:
    def __init__(self, port: str, *, baudrate: int = DEFAULT_BAUD, read_timeout_s: float = 0.05):
        self.port = port
        try:
            self._serial = serial.serial_for_url(port, baudrate=baudrate, timeout=read_timeout_s,
                                                 write_timeout=2.0, exclusive=None)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise TransportError(f"{port}: cannot open: {exc}") from exc
        self._write_lock = threading.Lock()
        self.bytes_read = 0
        self.bytes_written = 0
        self.closed = False

    def read(self) -> bytes:
        """Whatever is waiting (at least one byte, or b'' after the read timeout).

        Raises TransportError when the port has gone away."""
        try:
            waiting = self._serial.in_waiting
            data = self._serial.read(max(1, min(waiting, 1 << 16)))
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            if self.closed:
                return b""
            raise TransportError(f"{self.port}: link lost after {self.bytes_read} bytes read: {exc}") from exc
        self.bytes_read += len(data)
        return data

    def write(self, data: bytes) -> None:
        with self._write_lock:
            try:
                self._serial.write(data)
            except (serial.SerialException, OSError) as exc:
                raise TransportError(f"{self.port}: write failed after {self.bytes_written} bytes: {exc}") from exc
            self.bytes_written += len(data)

    def close(self) -> None:
        self.closed = True
        try:
            self._serial.close()
        except (serial.SerialException, OSError):
            pass
