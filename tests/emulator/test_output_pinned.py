"""The emulator's wire output for a seed is pinned: speed work on the block path (plant,
IMU bank, encoding) must leave every byte as it was.

The digests are golden data recorded from the emulator before its block path was optimised
(per-sample message objects and encode_frame, per-sample array writes). A deliberate change of
a model changes them: re-record them then, and say why in the commit. Re-recorded for protocol
2.0 (arrays sized by the rig: a count byte per SAMPLE, SIM_TRUTH and SET_TARGETS, a u16 state
word): the decoded samples and truth of every scenario are the 1.0 ones field for field. Re-recorded for
issue 15's physical error model (joint errors 1 mm rms, potentiometer zero 0.2 mm, gain 0.3 %,
0.25 mm backlash; the potentiometers' zero and gain drawn from the geometry seed, as the bench's):
only the potentiometer counts and the true geometry's poses changed; sizes are the same. They depend on numpy's float64 cos/sin/arctan2/hypot giving the same bits as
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
        (100822, "f2ee6ea010f72b0ba6e19c8b5fab51fd01b0e75297fa9d8bc23008e7ad332f8f")),
    "1000 Hz, setpoints every 320 ms (a jam inside a block)": (
        (1000, 4.0, 320, None),
        (524056, "ab3a119a83ceb298e7424b18c13430728d60e3facf1cd105f7d64a84b1981914")),
    "500 Hz, setpoints every 7 ms": (
        (500, 4.0, 7, None),
        (252274, "027d37b107f71b0ae78c8a3814b6898d366a32fde1edec7d5510307f30ca2b10")),
    "dead IMU, TX corruption, stall and reboot": (
        (200, 3.0, 20, EmulatorConfig(seed=3, faults=FaultConfig(imu_dead=1, imu_dead_at_s=1.0, tx_corrupt_rate=1e-3,
                                                                 stall_at_s=1.5, stall_s=0.2, reboot_at_s=2.2))),
        (50057, "29d134325a20ea21251bc09cd37475e83c235301ac90529d6584c25dfadf3410")),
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

