"""The tripod gimbal's firmware (a loop file's image, estimators_loops.c): its on-board direct
kinematics (Table 2 row 7, the loop-closure iteration of tripod-manipulator-kinematics eqs. 3-12
in single precision, warm-started sample to sample) matches the host's solve of the same
potentiometer counts (the kind's solve_direct, double precision, converged to 1e-10 mm), while
the legs move; rows 5-6 are refused; a rig the solver cannot close gives NaN, not a pose."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from firmware_proto import FLAG_ACK_REQUESTED
from firmware_proto import messages as m
from firmware_proto.samples import is_sample
from hil.core.kinematics.interface import DK_OK
from hil.core.rig import pot_to_length_mm, resolve_rig
from hil.devices.virtual_board import VirtualBoard

from .conftest import BOOT_US, BoardSession, FIRMWARE_DIR, build_rig_image

pytestmark = pytest.mark.firmware

RIG = "tripod_gimbal"
# The board stops at a closure residual of 3e-4 mm (float32's floor for a 19-factor circuit is
# ~5e-5 mm, gen_onboard_loops.FLOAT_TOL_MM); on the 10 mm platform that is ~3e-5 rad of rotation,
# and the tripod's direct kinematics amplifies it (condition ~40): a few 1e-3 deg, 1e-3 mm.
POSE_TOL_MM = 2e-3
POSE_TOL_DEG = 1e-2


@pytest.fixture(scope="module")
def firmware(built, tmp_path_factory):
    """The tripod's image, built from its generated rig_config.h into a scratch directory."""
    out = tmp_path_factory.mktemp("tripod_onboard")
    image = build_rig_image(RIG, out)
    assert "RIG_ONBOARD_KIND_LOOPS" in (out / "rig_config.h").read_text()
    return image


def _drive_open_loop(board: VirtualBoard, drive, duration_us: float, session: BoardSession) -> list:
    """Runs the board while the plant's actuators take `drive` (the firmware's controller has no
    targets, so it drives nothing): the legs move at drive / 127 of their speed limit."""
    frames = []
    step_us = 2_000.0
    end = board.now_us + duration_us
    while board.now_us < end:
        board.plant.step(step_us * 1e-6, drive=list(drive))
        frames += session.run_us(step_us)
    return frames


def _streaming_row7(board: VirtualBoard) -> BoardSession:
    """The booted board streaming row 7 (pots and the on-board loop solve) every millisecond."""
    session = BoardSession(board)
    session.run_us(BOOT_US)
    session.send(m.Configure(period_us=1_000, sensor_mask=int(m.SensorMask.POTS), work_mode=int(m.WorkMode.NR),
                             watchdog_ms=0))
    session.send(m.Start())
    return session


def _row7(firmware, drive, duration_us: float):
    rig = resolve_rig(RIG)
    with VirtualBoard(rig, firmware, seed=5) as board:
        session = _streaming_row7(board)
        frames = _drive_open_loop(board, drive, duration_us, session)
        session.send(m.Stop())
        frames += session.run_us(20_000.0)
    assert not session.of(m.Nack)
    samples = [f.msg for f in frames if is_sample(f.msg)]
    onboard = {o.t_us: o for o in session.of(m.Onboard, frames)}
    assert len(samples) >= 8 and all(s.t_us in onboard for s in samples)
    ob = [onboard[s.t_us] for s in samples]
    assert all(o.work_mode == int(m.WorkMode.NR) and len(o.pose) == 6 for o in ob)
    return rig, np.array([s.pot for s in samples]), np.array([o.pose for o in ob]), np.array([o.angle_deg for o in ob])


def _host_track(rig, pots):
    """The host's direct kinematics of each sample's counts, warm-started along the samples."""
    mech = rig.mechanism
    q = mech.home_q
    poses = []
    for raw in pots:
        step = mech.solve_direct(pot_to_length_mm(rig, raw), q)
        assert step.status == DK_OK, step
        q = step.q
        pose = step.pose.copy()
        pose[3:] = np.degrees(pose[3:])
        poses.append(pose)
    return np.array(poses)


def test_onboard_loop_solve_matches_the_host_while_the_legs_move(firmware):
    # slides 1 and 3 out, 2 in, the legs' lengths apart: the platform translates and tilts
    drive = (2, -2, 1, 1, -1, 1)
    rig, pots, board_pose, angles = _row7(firmware, drive, 1_600_000)
    assert np.all(np.isnan(angles))  # row 7 computes the pose only
    host = _host_track(rig, pots)
    assert np.all(np.isfinite(board_pose))
    assert np.abs(board_pose[:, :3] - host[:, :3]).max() < POSE_TOL_MM
    assert np.abs(board_pose[:, 3:] - host[:, 3:]).max() < POSE_TOL_DEG
    # the legs moved: the comparison covers a changing pose, not one repeated sample
    assert np.ptp(pots, axis=0).min() >= 20
    assert np.ptp(host[:, 3:], axis=0).max() > 1.0


def test_rows_5_and_6_are_refused_and_row_7_accepted(firmware):
    rig = resolve_rig(RIG)
    with VirtualBoard(rig, firmware, seed=2) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        for mode in (m.WorkMode.RAW_ANGLES, m.WorkMode.KALMAN, m.WorkMode.LLS_COMPLEMENTARY, m.WorkMode.NR):
            seq = session.send(m.Configure(period_us=20_000, sensor_mask=0x101, work_mode=int(mode), watchdog_ms=0),
                               flags=FLAG_ACK_REQUESTED)
            new = session.run_us(5_000.0)
            nacks = [n for n in session.of(m.Nack, new) if n.acked_seq == seq]
            acks = [a for a in session.of(m.Ack, new) if a.acked_seq == seq]
            if mode == m.WorkMode.NR:
                assert acks and not nacks
            else:
                assert nacks and nacks[0].reason == m.NackReason.BAD_VALUE and not acks


def test_generated_chains_are_the_hosts_compiled_model():
    """gen_onboard_loops writes the loop model's factors as they are (codes, variables, signs,
    constants) and the platform path's and circuits' shared prefixes as they are."""
    sys.path.insert(0, str(FIRMWARE_DIR))
    try:
        import gen_onboard_loops
    finally:
        sys.path.remove(str(FIRMWARE_DIR))
    rig = resolve_rig(RIG)
    model = rig.mechanism.loops.model
    assert gen_onboard_loops.serves(rig.mechanism)
    codes, first, constants, _ = gen_onboard_loops._chains(model)
    chains = [c.factors for c in model.circuits] + [model.platform_path]
    assert first == list(np.cumsum([0] + [len(c) for c in chains]))
    flat = [f for c in chains for f in c]
    for (code, var, sign), f in zip(codes, flat):
        if f.constant is None:
            assert code < 6 and var == f.variable and sign == f.sign
        else:
            np.testing.assert_array_equal(constants[code & 0x7F], np.asarray(f.constant)[:3].ravel())
    # the tripod's two circuits both leave the base through leg 1 (C1, P1, S1): 9 shared factors
    assert gen_onboard_loops._common_prefix(list(chains[0]), list(chains[1])) == 9


def test_counts_that_do_not_close_give_nan_not_a_pose(firmware):
    """Slides driven apart until the loops cannot close: the board's pose turns NaN, and every
    pose it does report is the host's solve of the same counts."""
    rig = resolve_rig(RIG)
    with VirtualBoard(rig, firmware, seed=3) as board:
        session = _streaming_row7(board)
        frames = _drive_open_loop(board, (127, -127, 0, 0, 0, 0), 600_000, session)
    samples = [f.msg for f in frames if is_sample(f.msg)]
    onboard = {o.t_us: o for o in session.of(m.Onboard, frames)}
    mech = rig.mechanism
    q, failed = mech.home_q, 0
    for s in samples:
        pose = np.array(onboard[s.t_us].pose)
        host = mech.solve_direct(pot_to_length_mm(rig, s.pot), q)
        q = host.q if host.status == DK_OK else mech.home_q
        if np.all(np.isnan(pose)):
            failed += 1
        else:
            assert np.all(np.isfinite(pose)) and host.status == DK_OK
            assert np.abs(pose[:3] - host.pose[:3]).max() < POSE_TOL_MM
    assert failed >= 1  # the slides 60 mm apart (one at each end of its stroke) do not assemble
