"""A device endpoint reached like hardware: through a pseudo-terminal.

`PtyLink(endpoint)` opens a pty in raw mode, optionally symlinks its slave path to a stable
name, and runs the endpoint (an `EmulatedDevice`, or the simavr virtual board) in a thread:
bytes the host writes to the slave side go to `endpoint.receive`, and the frames
`endpoint.advance` returns are written back. Any serial client, pyserial included, opens
`link.path` as it would open /dev/ttyACM0.

Pacing: device time runs at `speed` times wall-clock time (1.0 is real time; a faster clock
keeps every timing relation of the session, only compressed). Frames that do not fit into the
bounded TX buffer (`tx_buffer_bytes`, a USB-serial adapter's queue) while the host is not
reading are skipped and reported to the endpoint, as firmware with a full TX ring does.
A disconnect fault closes the master side: the host sees the port vanish.
"""

from __future__ import annotations

import errno
import os
import re
import select
import stat
import threading
import time
import tty
from collections import deque
from pathlib import Path

from hil.errors import HilError


class PtyError(HilError):
    """The pseudo-terminal could not be set up."""


_PTY_PATH = re.compile(r"/dev/(pts/\d+|ttys\d+)")


def _is_own_old_link(path: Path) -> bool:
    """A symlink to a pty slave that is gone or still a pty: what an earlier `--link` left."""
    if not path.is_symlink():
        return False
    target = os.readlink(path)
    if not _PTY_PATH.fullmatch(target):
        return False
    try:
        return stat.S_ISCHR(os.stat(target).st_mode)
    except FileNotFoundError:
        return True
    except OSError:
        return False


def check_link_path(path: str | os.PathLike[str]) -> Path:
    """Refuse a `--link` path that holds anything but an old pty symlink (which is replaced)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise PtyError(f"--link {path}: the folder {path.parent} does not exist")
    if not os.path.lexists(path) or _is_own_old_link(path):
        return path
    if path.is_symlink():
        what = f"a symlink to {os.readlink(path)}, not to a pty"
    elif path.is_dir():
        what = "a folder"
    elif path.is_file():
        what = "a regular file"
    else:
        what = "a device, pipe or socket"
    raise PtyError(f"--link {path}: exists and is {what}; hil emulate replaces only its own old symlink to a pty")


def open_pty() -> tuple[int, int, str]:
    """(master fd, slave fd, slave path), both sides raw (no echo, no line editing)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    tty.setraw(master)
    os.set_blocking(master, False)
    return master, slave, os.ttyname(slave)


class PtyLink:
    def __init__(self, endpoint, *, speed: float = 1.0, link_path: str | os.PathLike[str] | None = None,
                 tx_buffer_bytes: int = 64 * 1024, batch_s: float = 0.005):
        if speed <= 0:
            raise PtyError(f"emulator speed must be positive, got {speed}")
        self.endpoint = endpoint
        self.speed = speed
        self.tx_buffer_bytes = tx_buffer_bytes
        self.batch_s = batch_s
        self._master, self._slave, self.path = open_pty()
        self.link_path = None
        if link_path:
            try:
                self._make_link(check_link_path(link_path))
            except (OSError, PtyError) as exc:
                self.close()
                if isinstance(exc, PtyError):
                    raise
                raise PtyError(f"--link {link_path}: cannot create the symlink to {self.path}: "
                               f"{exc.strerror or exc}") from None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pending: deque[bytes] = deque()
        self._pending_bytes = 0
        self.bytes_in = 0
        self.bytes_out = 0
        self.frames_skipped = 0
        self.error: BaseException | None = None
        self.closed = False

    def _make_link(self, path: Path) -> None:
        # a new symlink under a temporary name renamed over the old one: the path never
        # points at anything but a pty, and nothing but an old pty link is replaced
        tmp = path.with_name(f".{path.name}.hil-link-{os.getpid()}")
        os.symlink(self.path, tmp)
        try:
            if os.path.lexists(path) and not _is_own_old_link(path):
                raise PtyError(f"--link {path}: appeared while the emulator started; it is not replaced")
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        self.link_path = path

    @property
    def started(self) -> bool:
        return self._thread is not None

    @property
    def name(self) -> str:
        return str(self.link_path) if self.link_path else self.path

    def start(self) -> PtyLink:
        self._thread = threading.Thread(target=self._run_guarded, name="pty-device", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self.close()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the device loop ends (disconnect or stop); True if it ended."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link_path is not None:
            try:
                if os.readlink(self.link_path) == self.path:  # still ours, not a newer emulator's
                    self.link_path.unlink()
            except OSError:
                pass

    def __enter__(self) -> PtyLink:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- loop ------------------------------------------------------------------------

    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # noqa: BLE001 - reported through .error, the link closes
            self.error = exc
        finally:
            self.close()

    def _run(self) -> None:
        # The device runs in batches of `batch_s` wall-clock time (and at once when host bytes
        # arrive, so replies are prompt): samples reach the host in bursts, as through a USB-serial
        # adapter's latency timer, and commands take effect at the next batch, as in a firmware
        # loop that polls its UART between samples. Every sample keeps its exact device time.
        ep = self.endpoint
        t0 = time.monotonic()
        master = self._master
        last_advance = t0
        while not self._stop.is_set():
            now = time.monotonic()
            wait_s = max(0.0, last_advance + self.batch_s - now)
            wlist = [master] if self._pending else []
            try:
                readable, writable, _ = select.select([master], wlist, [], wait_s)
            except (OSError, ValueError):
                return
            got = False
            if readable:
                try:
                    data = os.read(master, 65536)
                except BlockingIOError:
                    data = b""
                except OSError as exc:
                    if exc.errno == errno.EIO:  # no process has the slave open: keep waiting
                        data = b""
                        time.sleep(0.001)
                    else:
                        raise
                if data:
                    self.bytes_in += len(data)
                    ep.receive(data)
                    got = True
            now = time.monotonic()
            if got or now - last_advance >= self.batch_s:
                last_advance = now
                for frame in ep.advance((now - t0) * self.speed * 1e6):
                    self._queue(frame)
                if ep.disconnected:
                    self._flush_pending()
                    return
            self._flush_pending()

    def _queue(self, frame: bytes) -> None:
        if self._pending_bytes + len(frame) > self.tx_buffer_bytes:
            self.frames_skipped += 1
            self.endpoint.note_tx_skipped(1)
            return
        self._pending.append(frame)
        self._pending_bytes += len(frame)

    def _flush_pending(self) -> None:
        while self._pending:
            data = b"".join(self._pending)
            try:
                n = os.write(self._master, data)
            except BlockingIOError:
                return
            except OSError as exc:
                if exc.errno in (errno.EIO, errno.EAGAIN):
                    return
                raise
            self.bytes_out += n
            self._pending.clear()
            self._pending_bytes = 0
            if n < len(data):
                rest = data[n:]
                self._pending.append(rest)
                self._pending_bytes = len(rest)
                return
