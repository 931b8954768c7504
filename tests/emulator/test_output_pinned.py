"""The emulator's wire output for a seed is pinned: speed work on the block path (plant,
IMU bank, encoding) must leave every byte as it was.

The digests are golden data recorded from the emulator before its block path was optimised
(per-sample message objects and encode_frame, per-sample array writes). A deliberate change of
a model changes them: re-record them then, and say why in the commit. They depend on numpy's
float64 cos/sin/arctan2/hypot giving the same bits, as they do on x86-64 without AVX-512."""

import hashlib
from pathlib import Path

import pytest

from hil.emulator.device import EmulatedDevice, EmulatorConfig, free_run
from hil.emulator.faults import FaultConfig
from hil.rig import resolve_rig
from hil.trajectory import sine_trajectory

SCENARIOS = {
    # (rate Hz, device seconds, setpoint interval ms, config) -> (bytes, sha256)
    "200 Hz, setpoints every 20 ms": (
        (200, 4.0, 20, None),
        (97622, "f02f0d9a6a8a5ebeeba3b0e44e57dc036d4b72e622f9319cf66212bf58c8ed15")),
    "1000 Hz, setpoints every 320 ms (a jam inside a block)": (
        (1000, 4.0, 320, None),
        (507420, "6a24ebd6e34e377aa89570e6e3e9e9ce6b1c34e7d7336d690a497fde39684a21")),
    "500 Hz, setpoints every 7 ms": (
        (500, 4.0, 7, None),
        (244266, "fb9e5ebe060cfb9649f17be839aced5761b619916970193d9a5cd0251ffcafe0")),
    "dead IMU, TX corruption, stall and reboot": (
        (200, 3.0, 20, EmulatorConfig(seed=3, faults=FaultConfig(imu_dead=1, imu_dead_at_s=1.0, tx_corrupt_rate=1e-3,
                                                                 stall_at_s=1.5, stall_s=0.2, reboot_at_s=2.2))),
        (48469, "d4ce448ceaf705b5cbbb475f4f9d8582946bb7872dc81661fae49c7752bc4c3c")),
}


def _cpu_has_avx512() -> bool:
    try:
        return " avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


# numpy dispatches its float64 transcendental functions to SVML kernels on AVX-512 CPUs,
# whose last bits differ, so the golden digests only hold where they were recorded.
pytestmark = pytest.mark.skipif(_cpu_has_avx512(), reason="digests recorded on x86-64 without AVX-512")


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


def _session_bytes(rig, rate_hz, seconds, setpoint_ms, config) -> bytes:
    dev = EmulatedDevice(rig, config)
    frames = free_run(dev, sine_trajectory(rig, seconds), rate_hz, seconds, setpoint_ms)
    return b"".join(f for step in frames for f in step)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_emulator_bytes_for_a_seed_are_unchanged(rig, name):
    (rate_hz, seconds, setpoint_ms, config), (size, digest) = SCENARIOS[name]
    data = _session_bytes(rig, rate_hz, seconds, setpoint_ms, config)
    assert (len(data), hashlib.sha256(data).hexdigest()) == (size, digest)
