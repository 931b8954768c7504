"""pytest plugin (entry point `hil`): a `bench` fixture for users' own bench tests.

    def test_platform_reaches_target(bench):
        bench.client.configure(period_us=5000)
        bench.client.set_targets([210.0, 200.0, 205.0], wait_ack=True)
        ...

By default `bench` is the emulated paper bench behind a real pty (the same bytes as
hardware). `--bench-port PORT` points it at a real device (a port or pyserial URL) instead;
`--bench-rig RIG` picks the rig file, `--bench-speed S` the emulator's clock speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest


def pytest_addoption(parser) -> None:
    group = parser.getgroup("hil", "hardware-in-the-loop bench")
    group.addoption("--bench-port", default=None, metavar="PORT",
                    help="serial port or pyserial URL of a real bench controller (default: the emulator)")
    group.addoption("--bench-rig", default="planar_3rpr_paper", metavar="RIG",
                    help="rig file or name in rigs/ (default planar_3rpr_paper)")
    group.addoption("--bench-speed", type=float, default=1.0, metavar="S",
                    help="emulator clock speed relative to real time (default 1)")


@dataclass
class Bench:
    """A connected bench: `client` (hil.host.device.DeviceClient, handshake done), `rig`, `port`;
    `device` is the emulated endpoint (None on hardware), `emulated` says which."""

    rig: Any
    port: str
    client: Any
    device: Any = None
    link: Any = None
    tmp_path: Path | None = None
    _sessions: list = field(default_factory=list)

    @property
    def emulated(self) -> bool:
        return self.device is not None

    def run_session(self, trajectory: str = "sine", duration_s: float = 2.0, rate_hz: float = 200.0,
                    out: Path | None = None, **options):
        """Run a recorded session on this bench (its own client on the same port); returns
        hil.host.session.SessionStats. The fixture's client is closed first (one client per port)."""
        from hil.host.session import SessionConfig, SessionRunner
        from hil.core.trajectory import trajectory_from_spec

        self.client.close()
        out = out or (self.tmp_path / f"session{len(self._sessions)}.mcap")
        config = SessionConfig(rig=self.rig, trajectory=trajectory_from_spec(self.rig, trajectory, duration_s),
                               out=out, rate_hz=rate_hz, port=self.port, trajectory_spec=trajectory, **options)
        stats = SessionRunner(config, progress=False).run()
        self._sessions.append(stats)
        return stats


@pytest.fixture
def bench(request, tmp_path):
    # Lazy imports: this plugin is loaded into every pytest run of the environment, bench or not.
    from hil.host.device import DeviceClient
    from hil.core.rig import resolve_rig

    opts = request.config.option
    rig = resolve_rig(opts.bench_rig)
    device = link = client = None
    port = opts.bench_port
    # Every failure path tears down what was started: a handshake that fails (a wrong port, an
    # endpoint that never answers, an incompatible device) must not leave the emulator's pty and
    # its thread, nor the client's threads, running into the next test.
    try:
        if port is None:
            from hil.devices.emulator.device import EmulatedDevice
            from hil.devices.emulator.pty import PtyLink

            device = EmulatedDevice(rig)
            link = PtyLink(device, speed=opts.bench_speed).start()
            port = link.path
        client = DeviceClient(port)
        client.open()
        yield Bench(rig=rig, port=port, client=client, device=device, link=link, tmp_path=tmp_path)
    finally:
        try:
            if client is not None:
                client.close()
        finally:
            if link is not None:
                link.stop()
