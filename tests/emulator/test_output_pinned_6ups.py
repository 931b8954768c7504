"""The 6-UPS emulator's wire output for a seed is pinned, as the 3-RPR's is
(tests/emulator/test_output_pinned.py): speed work on the spatial block path (the kind's
`body_motion`, `inverse`, `body_angles`, the plant's Newton solves and pose derivatives, the
IMU bank, SIM_TRUTH) must leave every byte as it was.

Golden data recorded from commit e0ff35b, before the per-block overhead of the spatial path
was removed (issue 10: the emulator at 20 ms setpoints). A deliberate change of a model
changes them: re-record them then, and say why in the commit. As for the 3-RPR, the child
interpreter turns numpy's AVX-512 dispatch off (the digests were the same with it on)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.emulator.test_output_pinned import _avx512_features

ROOT = Path(__file__).resolve().parents[2]

SCENARIOS = {
    # name -> ((rate Hz, device seconds, setpoint interval ms, seed-3 faults?), (bytes, sha256))
    "200 Hz, setpoints every 20 ms": (
        (200, 4.0, 20, False), (188022, "81b8f75df93cb59de7ceefad7ccb3a6094a54f7f14f1113ad3d808155f2c0fe3")),
    "200 Hz, setpoints every 320 ms": (
        (200, 4.0, 320, False), (195542, "b365409304c9d7cd1b1d9f1db01ded174d421d74ef0615ce2742f00c06d66a89")),
    "1000 Hz, setpoints every 320 ms (64-sample blocks)": (
        (1000, 2.0, 320, False), (526187, "e270f8a31e6338d3485ba2f51453eebaa38fa6f6f8263dd0547dbef2efdde2b5")),
    "500 Hz, setpoints every 7 ms": (
        (500, 2.0, 7, False), (235257, "63e3ba94620dff2c8a6ad002fe96707989393dcfa3cf87f3fe6c52c2330b614c")),
    "dead IMU, TX corruption, stall and reboot": (
        (200, 3.0, 20, True), (93330, "0db9a244910051a4427b8a94a792b3aa9a42a10bdddec3f933309bf1c61937fb")),
}

_CHILD = """
import hashlib, json, sys
from tests.emulator.test_output_pinned import _session_bytes
from tests.emulator.test_output_pinned_6ups import SCENARIOS
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.core.rig import resolve_rig
rig = resolve_rig("stewart_6ups_bench")
faults = EmulatorConfig(seed=3, faults=FaultConfig(imu_dead=1, imu_dead_at_s=1.0, tx_corrupt_rate=1e-3,
                                                   stall_at_s=1.5, stall_s=0.2, reboot_at_s=2.2))
out = {}
for name, ((rate, seconds, setpoint_ms, with_faults), _) in SCENARIOS.items():
    data = _session_bytes(rig, rate, seconds, setpoint_ms, faults if with_faults else None)
    out[name] = [len(data), hashlib.sha256(data).hexdigest()]
json.dump(out, sys.stdout)
"""


@pytest.fixture(scope="module")
def digests():
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(_avx512_features())}
    proc = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_6ups_emulator_bytes_for_a_seed_are_unchanged(digests, name):
    _, (size, digest) = SCENARIOS[name]
    assert tuple(digests[name]) == (size, digest)
