"""The host's stabiliser schedule fed with raw IMU registers of a known base motion."""

from __future__ import annotations

import time

import numpy as np

from hil.core.kinematics.interface import rotation_rpy
from hil.core.rig import resolve_rig
from hil.host.stabilizer import StabilizerSchedule, session_setpoints

from tests.stabilization import plant_loop


def _registers(rig, k, w_body, f_body):
    imu = rig.imus[k]
    f_s = imu.R_body_sensor.T @ f_body
    w_s = np.degrees(imu.R_body_sensor.T @ w_body)
    return [int(round(v)) for v in f_s / imu.accel_lsb_mps2] + [int(round(v)) for v in w_s / imu.gyro_lsb_dps]


def test_schedule_estimates_the_base_lines_from_the_raw_registers_and_sends_every_sample():
    rig = resolve_rig("tripod_gimbal")
    sched = session_setpoints(rig, "tripod_gimbal", "feedforward", 200.0)
    assert isinstance(sched, StabilizerSchedule)
    base = next(i for i, imu in enumerate(rig.imus) if imu.body == "base")
    valid = (1 << len(rig.imus)) - 1
    sched.restart(0, 0)
    sent = 0
    for i in range(600):
        t = i / 200
        (r, p), (rd, pd) = plant_loop.base_attitude(t)
        regs = [0] * (6 * len(rig.imus))
        regs[6 * base: 6 * base + 6] = _registers(rig, base, plant_loop.body_rates(r, p, rd, pd),
                                                  rotation_rpy(r, p, 0.0).T @ [0, 0, 9.80665])
        t_us = int(round(t * 1e6))
        # arrivals on the host's wall clock, as ReceivedFrame.t_host_ns (the loop runs faster than
        # the device's time: every sample is answered before the next one)
        sched.observe(t_us, regs, valid, time.time_ns())
        sent += sched.setpoint_due(t_us) is not None
    assert sent == 600
    state = sched.state(t_us)
    # the gyro's LSB is 0.015 deg/s: the lines come back to a few thousandths of a degree
    assert np.allclose(state["base_line_deg"], plant_loop.AMP_DEG, atol=0.004)
    assert state["active"] and state["stroke_clips"] == 0 and state["speed_clips"] == 0
