"""The emulator's wire output for a seed is pinned: speed work on the block path (plant,
IMU bank, encoding) must leave every byte as it was.

The digests are golden data recorded from the emulator before its block path was optimised
(per-sample message objects and encode_frame, per-sample array writes). A deliberate change of
a model changes them: re-record them then, and say why in the commit. Re-recorded for protocol
2.0 (arrays sized by the rig: a count byte per SAMPLE, SIM_TRUTH and SET_TARGETS, a u16 state
word): the decoded samples and truth of every scenario are the 1.0 ones field for field. Re-recorded for
issue 15's physical error model (joint errors 1 mm rms, potentiometer zero 0.2 mm, gain 0.3 %,
0.25 mm backlash; the potentiometers' zero and gain drawn from the geometry seed, as the bench's):
only the potentiometer counts and the true geometry's poses changed; sizes are the same. Re-recorded for issue 15's MPU-9250 timing (imu_timing: the DLPF as configured, default DLPF_CFG 0 / A_DLPF_CFG 0 / SMPLRT_DIV 7, and each IMU read at its own instant within the sample at 100 kHz I²C): only the IMU registers changed (with the timing off every scenario gives the previous digests, checked when re-recording). They depend on numpy's float64 cos/sin/arctan2/hypot giving the same bits as
numpy's AVX2 kernels."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

try:
    from numpy._core._multiarray_umath import __cpu_features__
except ImportError:  # numpy 1.x
    from numpy.core._multiarray_umath import __cpu_features__

from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig, free_run
from hil.devices.emulator.faults import FaultConfig
from hil.core.rig import resolve_rig
from hil.core.trajectory import sine_trajectory

ROOT = Path(__file__).resolve().parents[2]

SCENARIOS = {
    # (rate Hz, device seconds, setpoint interval ms, config) -> (bytes, sha256)
    "200 Hz, setpoints every 20 ms": (
        (200, 4.0, 20, None),
        (100822, "bec12e023fcab6334ecbac1fbeb39712a44932cb3ac15330ed41acbec470b209")),
    "1000 Hz, setpoints every 320 ms (a jam inside a block)": (
        (1000, 4.0, 320, None),
        (524056, "04c475cb3f5521322c1cdb6fb9ae1d7d772359f584a43318092cada24eda8eb1")),
    "500 Hz, setpoints every 7 ms": (
        (500, 4.0, 7, None),
        (252274, "7d762136ac483e2ef49ca25422f7cfe2ec07736e853b9d0378077e3783a5bff1")),
    "dead IMU, TX corruption, stall and reboot": (
        (200, 3.0, 20, EmulatorConfig(seed=3, faults=FaultConfig(imu_dead=1, imu_dead_at_s=1.0, tx_corrupt_rate=1e-3,
                                                                 stall_at_s=1.5, stall_s=0.2, reboot_at_s=2.2))),
        (50057, "01755d88db48b03ace2bd4eb7a5b57a1c2f300267ddfe409d1855ad40d1e04c6")),
}


def _avx512_features() -> list[str]:
    """numpy's names of the AVX-512 features this CPU has (and numpy would dispatch to)."""
    return [name for name, on in __cpu_features__.items() if on and (name.startswith("AVX512") or name == "X86_V4")]


# numpy dispatches its float64 transcendental functions to SVML kernels on AVX-512 CPUs, whose
# last bits differ from the AVX2 kernels the digests were recorded with. numpy's documented
# NPY_DISABLE_CPU_FEATURES switch turns that dispatch off in a child interpreter, so the digests
# are checked on every CPU (on one without AVX-512 the list is empty and nothing changes).
_CHILD = """
import hashlib, json, sys
from tests.emulator.test_output_pinned import SCENARIOS, _session_bytes
from hil.core.rig import resolve_rig
rig = resolve_rig("planar_3rpr_paper")
out = {}
for name, (setup, _) in SCENARIOS.items():
    data = _session_bytes(rig, *setup)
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


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _session_bytes(rig, rate_hz, seconds, setpoint_ms, config) -> bytes:
    dev = EmulatedDevice(rig, config)
    frames = free_run(dev, sine_trajectory(rig, seconds), rate_hz, seconds, setpoint_ms)
    return b"".join(f for step in frames for f in step)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_emulator_bytes_for_a_seed_are_unchanged(digests, name):
    _, (size, digest) = SCENARIOS[name]
    assert tuple(digests[name]) == (size, digest)

