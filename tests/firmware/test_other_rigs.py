"""The firmware built for the 3-RPS and 3-RRS rigs' generated configurations (make's RIGS) streams
on the virtual board: INFO reports the rig's counts, a row-4 stream sends SAMPLEs of its shape with
every IMU valid and pot counts that follow the motion, the motor channels drive the legs (or cranks) toward
their targets, and the on-board rows (estimators_rs3.c) are accepted; test_onboard_vs_host_rs3.py
checks what they compute."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_proto import encode_frame
from firmware_proto import messages as m
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import VirtualBoard, firmware_for_rig

from .conftest import BOOT_US, BoardSession

pytestmark = pytest.mark.firmware


@pytest.mark.parametrize("name", ["rps3_bench", "rrs3_bench"])
def test_the_rig_streams_samples_of_its_shape_and_drives_its_motors(built, name):
    rig = resolve_rig(name)
    n_imu, n_act = len(rig.imus), len(rig.actuators)
    imu_mask = (1 << n_imu) - 1
    with VirtualBoard(rig, firmware_for_rig(rig)) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        info = session.query(m.GetInfo(), m.Info)
        assert (info.imu_count, info.act_count, info.sensor_mask) == (n_imu, n_act, imu_mask | 0x100)
        assert bytes(info.rig_id).rstrip(b"\0").decode() == rig.rig_id
        for mode in (0x5A, 0x6C, 0x07):
            session.send(m.Configure(period_us=5000, sensor_mask=imu_mask | 0x100, work_mode=mode, watchdog_ms=0))
        session.run_us(20_000)
        assert not session.of(m.Nack)
        start = board.plant.state.lengths_mm.copy()
        targets = [min(a.max_length_mm, max(a.min_length_mm, v + (-8.0 if k % 2 else 8.0)))
                   for k, (a, v) in enumerate(zip(rig.actuators, start))]
        session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
        frames = session.stream(mode=4, period_us=5000, duration_us=300_000, sensor_mask=imu_mask | 0x100)
        samples = session.of(m.Sample, frames)
        assert len(samples) > 40
        assert all(len(s.imu) == 6 * n_imu and len(s.pot) == len(s.drive) == n_act and s.state & 0xFF == imu_mask
                   for s in samples)
        assert len(encode_frame(samples[0], 0)) == 7 + 12 * n_imu + 3 * n_act + 8  # PROTOCOL.md: payload + framing
        # the pots follow the motion: each count moved the way its leg (or crank) was driven
        first, last = np.array(samples[0].pot, dtype=float), np.array(samples[-1].pot, dtype=float)
        assert np.all(np.sign(last - first) == np.sign(np.array(targets) - start))
        moved = board.plant.state.lengths_mm - start
        assert np.all(np.sign(moved) == np.sign(np.array(targets) - start)) and np.all(np.abs(moved) > 1.0)
