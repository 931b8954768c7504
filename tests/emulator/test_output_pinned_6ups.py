"""The 6-UPS emulator's wire output for a seed is pinned, as the 3-RPR's is
(tests/emulator/test_output_pinned.py): speed work on the spatial block path (the kind's
`body_motion`, `inverse`, `body_angles`, the plant's Newton solves and pose derivatives, the
IMU bank, SIM_TRUTH) must leave every frame as it was.

The digest is over every frame the device sends, decoded, with every field but the SAMPLE's
potentiometer counts: those come from the potentiometer model alone (nothing downstream of it
in the device reads them), which is not part of the spatial block path, so a change of that
model leaves this pin alone. Golden data recorded from commit e0ff35b, before the per-block
overhead of the spatial path was removed (issue 10: the emulator at 20 ms setpoints). A
deliberate change of another model changes them: re-record them then, and say why in the
commit. Re-recorded for issue 15's MPU-9250 timing (the DLPF and the sequential reads, hil/devices/emulator/imu_timing.py): with it off, every scenario gives the previous digests. As for the 3-RPR, the child interpreter turns numpy's AVX-512 dispatch off (the
digests were the same with it on)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.emulator.test_output_pinned import _avx512_features

ROOT = Path(__file__).resolve().parents[2]

SCENARIOS = {
    # name -> ((rate Hz, device seconds, setpoint interval ms, seed-3 faults?), (frames, sha256))
    "200 Hz, setpoints every 20 ms": (
        (200, 4.0, 20, False), (1602, "4615fa53be6765e1d2e5730b9cf91e2dc7f0776d58bc9dbd713907260498e8f2")),
    "200 Hz, setpoints every 320 ms": (
        (200, 4.0, 320, False), (1666, "fc1ca86835f178e3f72e34d4a36c6f700245cd478887c8b1cce033ea41437f6c")),
    "1000 Hz, setpoints every 320 ms (64-sample blocks)": (
        (1000, 2.0, 320, False), (4480, "1a8d2297ca0cfeee37cd36db580f3f0e757267b48c8c7ee7b10c573cf2189f49")),
    "500 Hz, setpoints every 7 ms": (
        (500, 2.0, 7, False), (2004, "6f579ec76abceff1a49b341fbee019643c562095995e352be453b3089c953d79")),
    "dead IMU, TX corruption, stall and reboot": (
        (200, 3.0, 20, True), (718, "2698533615cf77e3e7caed442ef86a6d8c29a898fa2760e2917dd1bd62eb8d7a")),
}

_CHILD = """
import dataclasses, hashlib, json, sys
from firmware_proto import StreamDecoder
from tests.emulator.test_output_pinned import _session_bytes
from tests.emulator.test_output_pinned_6ups import SCENARIOS
from hil.devices.emulator.device import EmulatorConfig
from hil.devices.emulator.faults import FaultConfig
from hil.core.rig import resolve_rig
rig = resolve_rig("stewart_6ups_bench")
# the joint error the golden data were recorded with, given explicitly (not the default's)
plain = EmulatorConfig(joint_error_mm=0.5)
faults = EmulatorConfig(seed=3, joint_error_mm=0.5, faults=FaultConfig(
    imu_dead=1, imu_dead_at_s=1.0, tx_corrupt_rate=1e-3, stall_at_s=1.5, stall_s=0.2, reboot_at_s=2.2))
out = {}
for name, ((rate, seconds, setpoint_ms, with_faults), _) in SCENARIOS.items():
    data = _session_bytes(rig, rate, seconds, setpoint_ms, faults if with_faults else plain)
    frames = StreamDecoder().feed(data)
    digest = hashlib.sha256()
    for f in frames:
        fields = {k: v for k, v in dataclasses.asdict(f.msg).items() if not (f.msg.NAME == "SAMPLE" and k == "pot")}
        digest.update(repr((f.seq, f.msg.NAME, fields)).encode())
    out[name] = [len(frames), digest.hexdigest()]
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
