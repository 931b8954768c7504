"""Serial transport: a port path or any pyserial URL, behind one small interface.

`open_transport("/dev/ttyACM0")`, `open_transport("/tmp/hil-emu")` (a pty or its symlink) and
`open_transport("socket://127.0.0.1:5000")` or `"loop://"` all give a `Transport`, so the device
client never knows what sits behind the port (pyserial's `serial_for_url` picks it).

Reads take everything that is waiting, in one block, on every transport. pyserial's
`in_waiting` is a byte count for serial ports and `loop://`, but only 0 or 1 for `socket://`
(a select poll), so reading `in_waiting` bytes there takes one byte per call; a socket is
therefore waited on with select and read without a timeout, up to READ_BLOCK bytes at a time.
"""

from __future__ import annotations

import os
import re
import select
import stat
import threading

import serial

from hil.devices import urls  # noqa: F401 - registers the emu:// and vboard:// schemes with pyserial
from hil.errors import HilError

DEFAULT_BAUD = 1_000_000  # the firmware's UART rate; ignored by ptys and sockets
READ_BLOCK = 1 << 16


class TransportError(HilError):
    """The port cannot be opened, or it went away."""


class Transport:
    def __init__(self, port: str, *, baudrate: int = DEFAULT_BAUD, read_timeout_s: float = 0.05):
        self.port = port
        self.read_timeout_s = read_timeout_s
        _refuse_non_port(port)
        try:
            self._serial = serial.serial_for_url(port, baudrate=baudrate, timeout=read_timeout_s,
                                                 write_timeout=2.0, exclusive=None)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise TransportError(f"{port}: cannot open the port: {_reason(exc)}") from None
        # Only a serial port or loop:// counts its waiting bytes; anything else with a file
        # descriptor (socket://) is polled with select and then read without waiting.
        self._poll_fd: int | None = None
        if not isinstance(self._serial, serial.Serial) and port.startswith("socket://"):
            self._poll_fd = self._serial.fileno()
            self._serial.timeout = 0
        # the in-process device behind an emu:// or vboard:// port (hil.devices.urls), None for any other port
        self.link = getattr(self._serial, "link", None)
        self._write_lock = threading.Lock()
        self.bytes_read = 0
        self.bytes_written = 0
        self.reads = 0
        self.closed = False

    def read(self) -> bytes:
        """Whatever is waiting, up to READ_BLOCK bytes (at least one byte, or b'' after the read
        timeout). Raises TransportError when the port has gone away."""
        try:
            if self._poll_fd is not None:
                ready, _, _ = select.select([self._poll_fd], [], [], self.read_timeout_s)
                data = self._serial.read(READ_BLOCK) if ready else b""
            else:
                waiting = self._serial.in_waiting
                data = self._serial.read(max(1, min(waiting, READ_BLOCK)))
        except (serial.SerialException, OSError, TypeError, AttributeError, ValueError) as exc:
            if self.closed:
                return b""
            raise TransportError(f"{self.port}: link lost after {self.bytes_read} bytes read: {exc}") from exc
        if data:
            self.reads += 1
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


def _refuse_non_port(port: str) -> None:
    """A path that names a regular file (or a folder) is not a port: refuse it before pyserial
    opens it read-write."""
    if "://" in port:
        return
    try:
        mode = os.stat(port).st_mode
    except OSError:
        return  # pyserial says why it cannot be opened
    if stat.S_ISREG(mode):
        raise TransportError(f"{port}: cannot open the port: it is a regular file, not a serial port")
    if stat.S_ISDIR(mode):
        raise TransportError(f"{port}: cannot open the port: it is a directory, not a serial port")


def _reason(exc: BaseException) -> str:
    """The operating system's reason, without pyserial's repetition of the port name."""
    for err in (exc, exc.__cause__, exc.__context__):
        if isinstance(err, OSError) and isinstance(err.errno, int) and err.errno > 0:
            return os.strerror(err.errno)
    text = str(exc)
    match = re.search(r"\[Errno (\d+)\]", text)
    if match:
        return os.strerror(int(match.group(1)))
    return text
