"""Shared set-up for the firmware and virtual-board tests: the built images, the rig, and a
helper that drives a `VirtualBoard` directly (no pty) with command frames."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from firmware_proto import StreamDecoder, encode_frame
from firmware_proto import messages as m
from firmware_proto.samples import as_sample, is_sample
from hil.core.estimation.config import EstimatorConfig
from hil.core.estimation.pipeline import estimate_batch
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import DEFAULT_FIRMWARE, LIBRARY_PATH, REPO_ROOT, TCA9548A_FIRMWARE, VirtualBoard

FIRMWARE_DIR = REPO_ROOT / "firmware_proto" / "firmware"
VBOARD_DIR = REPO_ROOT / "firmware_proto" / "vboard"
BOOT_US = 40_000.0


def _make(directory) -> str:
    result = subprocess.run(["make", "-C", str(directory)], capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def build_rig_image(rig_name: str, out, header_text: str | None = None):
    """`rig_name`'s image built into the scratch directory `out` from its generated rig_config.h
    (or from `header_text`); the path of its firmware.elf."""
    args = ["make", "-C", str(FIRMWARE_DIR), f"RIG={rig_name}", f"PYTHON={sys.executable}", f"BUILD={out}",
            f"RIG_HEADER={out}/rig_config.h", f"{out}/firmware.elf"]
    if header_text is not None:
        # newer than the generator and the rig file, so make keeps it
        (out / "rig_config.h").write_text(header_text)
    result = subprocess.run(args, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    return out / "firmware.elf"


def onboard_and_host(rig, session, frames, mode: int, filter_name: str, n_angles: int):
    """A stream's on-board results beside the host's chain on the same raw samples: (the host's
    batch estimates, the ONBOARD angles (N, n_angles), the ONBOARD poses (N, 6)), one per sample."""
    samples = [as_sample(f.msg, len(rig.imus)) for f in frames if is_sample(f.msg)]
    onboard = {o.t_us: o for o in session.of(m.Onboard, frames)}
    assert len(samples) >= 10 and all(s.t_us in onboard for s in samples)
    ob = [onboard[s.t_us] for s in samples]
    assert all(o.work_mode == mode and len(o.angle_deg) == n_angles and len(o.pose) == 6 for o in ob)
    t_us = np.array([s.t_us for s in samples], dtype=np.int64)
    imu = np.array([s.imu for s in samples]).reshape(-1, len(rig.imus), 6)
    pot = np.array([s.pot for s in samples])
    est = estimate_batch(rig, EstimatorConfig.for_rig(rig, filter=filter_name), t_us, imu, pot)
    return est, np.array([o.angle_deg for o in ob]), np.array([o.pose for o in ob])


def angle_diff_deg(a, b):
    """|a - b| wrapped to [0, 180] degrees."""
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def pose_deg(pose):
    """A spatial pose (N, 6) in mm and rad as mm and degrees."""
    out = np.array(pose, dtype=float)
    out[:, 3:] = np.degrees(out[:, 3:])
    return out


@pytest.fixture(scope="session")
def built() -> dict[str, str]:
    """Builds (incrementally) the firmware images and the board library; returns make's output."""
    if shutil.which("avr-gcc") is None:
        pytest.fail("avr-gcc is missing: `make test` installs gcc-avr, avr-libc and simavr when run as root")
    out = {"firmware": _make(FIRMWARE_DIR), "vboard": _make(VBOARD_DIR)}
    assert DEFAULT_FIRMWARE.exists() and TCA9548A_FIRMWARE.exists() and LIBRARY_PATH.exists()
    return out


@pytest.fixture(scope="session")
def rig():
    return resolve_rig("planar_3rpr_paper")


class BoardSession:
    """A virtual board plus a decoder: send commands, run device time, collect frames."""

    def __init__(self, board: VirtualBoard):
        self.board = board
        self.decoder = StreamDecoder()
        self.frames = []
        self._seq = 0

    def send(self, msg, flags: int = 0) -> int:
        seq = self._seq
        self.board.receive(encode_frame(msg, seq, flags))
        self._seq = (self._seq + 1) & 0xFFFF
        return seq

    def send_raw(self, data: bytes) -> None:
        self.board.receive(data)

    def run_us(self, duration_us: float) -> list:
        new = self.decoder.feed(b"".join(self.board.advance(self.board.now_us + duration_us)))
        self.frames.extend(new)
        return new

    def of(self, kind, frames=None) -> list:
        return [f.msg for f in (self.frames if frames is None else frames) if isinstance(f.msg, kind)]

    def query(self, msg, reply_type, budget_us: float = 20_000.0):
        new = []
        self.send(msg)
        new = self.run_us(budget_us)
        replies = self.of(reply_type, new)
        assert replies, f"no {reply_type.__name__} within {budget_us} µs; got {[type(f.msg).__name__ for f in new]}"
        return replies[-1]

    def stream(self, mode: int, period_us: int, duration_us: float, sensor_mask: int = 0x10F, watchdog_ms: int = 0):
        self.send(m.Configure(period_us=period_us, sensor_mask=sensor_mask, work_mode=mode, watchdog_ms=watchdog_ms))
        self.send(m.Start())
        new = self.run_us(duration_us)
        self.send(m.Stop())
        new += self.run_us(20_000.0)  # let the last frames of the TX ring out
        return new


@pytest.fixture
def make_board(built, rig):
    boards = []

    def factory(firmware=None, boot: bool = True, **kwargs) -> BoardSession:
        board = VirtualBoard(rig, firmware, **kwargs)
        boards.append(board)
        session = BoardSession(board)
        if boot:
            session.run_us(BOOT_US)
        return session

    yield factory
    for board in boards:
        board.close()


# Slow enough that simavr plus the lockstep models keep up on a shared two-core machine.
VBOARD_PTY_SPEED = 0.25


@pytest.fixture
def bench(built, rig, tmp_path):
    """The harness plugin's `bench` fixture, served by the firmware on the virtual board: the
    harness's own bench tests (tests/harness/test_bench_fixture.py) run against it unchanged."""
    from hil.host.device import DeviceClient
    from hil.devices.emulator.pty import PtyLink
    from hil.host.pytest_plugin import Bench

    board = VirtualBoard(rig)
    link = PtyLink(board, speed=VBOARD_PTY_SPEED).start()
    client = DeviceClient(link.path)
    client.open()
    b = Bench(rig=rig, port=link.path, client=client, device=board, link=link, tmp_path=tmp_path)
    try:
        yield b
    finally:
        client.close()
        link.stop()
        board.close()
