from pathlib import Path

import pytest

from hil.emulator.device import EmulatorConfig
from hil.rig import resolve_rig
from hil.session import SessionConfig, SessionRunner
from hil.trajectory import trajectory_from_spec

SESSION_S = 8.0
RATE_HZ = 57.85  # the paper's experiment (Table 2, row 4)


def record_emulated_session(out, duration_s=SESSION_S, seed=1, camera=None, speed=4.0):
    """A real emulated session: emulator behind a pty, session runner, MCAP recorder."""
    rig = resolve_rig("planar_3rpr_paper")
    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", duration_s, seed), out=Path(out),
                           rate_hz=RATE_HZ, emulator=EmulatorConfig(seed=seed, joint_error_mm=0.5),
                           emulator_speed=speed, camera=camera, trajectory_spec="random")
    SessionRunner(config, progress=False).run()
    return out


@pytest.fixture(scope="session")
def emulated_session(tmp_path_factory):
    return record_emulated_session(tmp_path_factory.mktemp("session") / "session.mcap")
