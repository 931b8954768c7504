"""The stabiliser in the loop with the emulator (its plant, IMU model and moving base), driven
through the device endpoint sample by sample with no pty and no clock: each setpoint acts from
the device's latest sample, which the schedule's unstamped clock predicts exactly. The closed
loop is judged against the open loop of the same seed (the same base motion), not a number."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_proto import FLAG_ACK_REQUESTED, StreamDecoder, encode_frame
from firmware_proto import messages as m
from firmware_proto.samples import imu_valid_mask
from hil.core.evaluation.stabilization import line_amplitudes_deg
from hil.core.rig import resolve_rig
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.host.device_time import U32Unwrap
from hil.host.stabilizer import session_setpoints

RATE_HZ = 200.0
PERIOD_US = int(1e6 / RATE_HZ)


def run_loop(mode: str, seconds: float, seed: int = 3):
    """(t_s (N,), platform world roll/pitch (N, 2) deg, base's (N, 2), the schedule)."""
    rig = resolve_rig("tripod_gimbal")
    device = EmulatedDevice(rig, EmulatorConfig.for_rig(rig, seed=seed, disturbance=rig.uav))
    sched = session_setpoints(rig, "tripod_gimbal", mode, RATE_HZ)
    sched.clock.stamped = False  # no host clock here: a setpoint acts from the latest sample
    decoder, unwrap, seq = StreamDecoder(), U32Unwrap(), 0

    def send(msg, flags=0):
        nonlocal seq
        device.receive(encode_frame(msg, seq, flags))
        seq += 1

    send(m.Configure(period_us=PERIOD_US, sensor_mask=imu_valid_mask(len(rig.imus)) | m.SensorMask.POTS,
                     work_mode=4, watchdog_ms=0), FLAG_ACK_REQUESTED)
    send(m.SetTargets(length_um=tuple(int(round(v * 1000)) for v in sched.controller.hold())))
    device.advance(5_000)
    send(m.Start(), FLAG_ACK_REQUESTED)
    t_us, base, platform, times = 5_000.0, [], [], []
    started = False
    while t_us < 5_000 + seconds * 1e6:
        t_us += PERIOD_US
        for data in device.advance(t_us):
            for frame in decoder.feed(data):
                msg = frame.msg
                if isinstance(msg, m.Sample):
                    t = unwrap(msg.t_us)
                    if not started:
                        sched.restart(t, t)
                        started = True
                    sched.observe(t, msg.imu, msg.state, 0)
                    targets = sched.setpoint_due(t)
                    send(m.SetTargets(length_um=tuple(int(round(v * 1000)) for v in targets)))
                elif isinstance(msg, m.SimBase):
                    times.append(unwrap.peek(msg.t_us) * 1e-6)
                    base.append(msg.base_rpy_deg[:2])
                    platform.append(msg.platform_rpy_deg[:2])
    return np.array(times), np.array(platform, dtype=float), np.array(base, dtype=float), sched


@pytest.fixture(scope="module")
def sessions():
    return {mode: run_loop(mode, 5.0) for mode in ("none", "harmonic")}


def test_closed_loop_session_attenuates_the_fundamental_against_the_open_loop_of_the_same_seed(sessions):
    t_o, open_deg, base_o, _ = sessions["none"]
    t_c, closed_deg, base_c, sched = sessions["harmonic"]
    assert np.allclose(base_o, base_c)  # the same seed moves the base the same way
    freqs = [sched.controller.config.f1_hz * k for k in (1, 2)]
    a_open = line_amplitudes_deg(t_o, open_deg, freqs, settle_s=3.0)
    a_closed = line_amplitudes_deg(t_c, closed_deg, freqs, settle_s=3.0)
    # held at home the platform rides the base's lines (0.5 and 0.2 deg in roll and pitch)
    assert np.allclose(a_open, line_amplitudes_deg(t_o, base_o, freqs, settle_s=3.0), rtol=0.05)
    # the figure: 20 dB at the fundamental, 10 dB at the second order
    assert a_closed[0] < a_open[0] / 10
    assert a_closed[1] < a_open[1] / np.sqrt(10)
    assert sched.controller.stroke_clips == 0
