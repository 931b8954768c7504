"""The 3-RPS and 3-RRS firmware's on-board work (Table 2 rows 5-7 for the generalised scheme,
estimators_rs3.c) in single precision matches the host's chain (hil.core.estimation, double
precision) on the same raw samples while the legs move: the body angles of each filter (a
3-RRS's couplers, which carry no IMU, NaN on both), the orientation-based pose over the three
legs (the kinds' forward_orientation) and the Newton-Raphson pose with 3 fixed iterations on the
potentiometer lengths. Rows that must stay refused are: unknown work modes, and every on-board
row of a rig without the IMUs the orientation-based pose needs."""

from __future__ import annotations

import inspect
import re
import sys

import numpy as np
import pytest

from firmware_proto import messages as m
from hil.core.estimation import observe
from hil.core.estimation.config import EstimatorConfig
from hil.core.kinematics import _rs3, _rs3_forward
from hil.core.rig import resolve_rig
from hil.devices.emulator.plant import ActuatorParams
from hil.devices.virtual_board import VirtualBoard
from hil.perf.firmware import RowRefused, measure_mode
from hil.perf.firmware_rows import rows_for_rig

from .conftest import BOOT_US, BoardSession, FIRMWARE_DIR, angle_diff_deg, build_rig_image, onboard_and_host, pose_deg

pytestmark = pytest.mark.firmware

RIGS = ("rps3_bench", "rrs3_bench")
FILTER_OF = {0x5C: "kalman", 0x6A: "accel", 0x6B: "complementary", 0x6C: "kalman", 7: "kalman"}
# float32 keeps the angles within ~2e-5 deg of the host's (atan2f, the filters). The pose's
# height amplifies a leg angle's error by the legs' conditioning (a few 1e-5 mm measured), the
# constrained x, y and yaw follow roll and pitch (a few 1e-6): a 25x margin.
ANGLE_TOL_DEG = 2e-4
POSE_TOL_MM = 1e-3
POSE_TOL_DEG = 1e-4
# three Newton steps from the previous sample's leg angles reach the float32 floor of the lengths
NR_TOL_MM = 1e-3
NR_TOL_DEG = 1e-3


def _gen_rig_config():
    sys.path.insert(0, str(FIRMWARE_DIR))
    try:
        import gen_rig_config
    finally:
        sys.path.remove(str(FIRMWARE_DIR))
    return gen_rig_config


@pytest.fixture(scope="module")
def images(built, tmp_path_factory):
    return {name: build_rig_image(name, tmp_path_factory.mktemp(name)) for name in RIGS}


def _session(image, rig, mode: int, duration_us: float, seed: int = 5):
    """A stream of `mode` while the legs (or cranks) move 6 mm apart, alternately out and in."""
    imu_mask = (1 << len(rig.imus)) - 1
    with VirtualBoard(rig, image, seed=seed) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        targets = [min(a.max_length_mm, max(a.min_length_mm, v + (-6.0 if k % 2 else 6.0)))
                   for k, (a, v) in enumerate(zip(rig.actuators, board.plant.state.lengths_mm))]
        session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
        frames = session.stream(mode=mode, period_us=20_000, duration_us=duration_us, sensor_mask=imu_mask | 0x100)
    assert not session.of(m.Nack)
    n_angles = sum(len(b.angles) for b in rig.mechanism.bodies)
    return onboard_and_host(rig, session, frames, mode, FILTER_OF[mode], n_angles)


def _check_angles(angles, host):
    # the same columns are NaN (a 3-RRS's couplers carry no IMU; nothing else here)
    assert np.array_equal(np.isnan(angles), np.isnan(host))
    assert np.nanmax(angle_diff_deg(angles, host)) < ANGLE_TOL_DEG


@pytest.mark.parametrize("mode", [0x6A, 0x6B, 0x6C], ids=lambda v: f"{v:x}")
@pytest.mark.parametrize("name", RIGS)
def test_onboard_angles_and_orientation_pose_match_the_host(images, name, mode):
    rig = resolve_rig(name)
    est, angles, pose = _session(images[name], rig, mode, 300_000)
    _check_angles(angles, est.angle_deg)
    host = pose_deg(est.pose["lls3"])  # the configuration's leg set: all three legs
    # where the host has no pose (a 3-RRS's raw crank angles whose coupler cannot reach) neither has the board
    assert np.array_equal(np.isnan(pose).any(axis=1), np.isnan(host).any(axis=1))
    ok = np.isfinite(host).all(axis=1)
    assert ok.sum() >= 8
    assert np.abs(pose[ok, :3] - host[ok, :3]).max() < POSE_TOL_MM
    assert angle_diff_deg(pose[ok, 3:], host[ok, 3:]).max() < POSE_TOL_DEG
    # the legs moved: the comparison covers changing poses, not one repeated sample
    assert np.ptp(host[ok, 2]) > 0.2 and np.ptp(host[ok, 4]) > 0.05


@pytest.mark.parametrize("name", RIGS)
def test_rows_5_send_the_filtered_angles_without_a_pose(images, name):
    rig = resolve_rig(name)
    est, angles, pose = _session(images[name], rig, 0x5C, 300_000)
    _check_angles(angles, est.angle_deg)
    assert np.all(np.isnan(pose))


@pytest.mark.parametrize("name", RIGS)
def test_onboard_newton_raphson_with_fixed_iterations_matches_the_host(images, name):
    rig = resolve_rig(name)
    est, angles, pose = _session(images[name], rig, 7, 500_000)  # the first sample takes the 20 initial iterations
    assert np.all(np.isnan(angles))  # row 7 reads lengths only
    assert est.nr_converged.all()
    host = pose_deg(est.pose["nr"])
    assert np.abs(pose[:, :3] - host[:, :3]).max() < NR_TOL_MM
    assert angle_diff_deg(pose[:, 3:], host[:, 3:]).max() < NR_TOL_DEG
    assert np.ptp(host[:, 2]) > 0.2


@pytest.mark.parametrize("name", RIGS)
def test_unknown_work_modes_are_refused(images, name):
    rig = resolve_rig(name)
    with VirtualBoard(rig, images[name]) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        for mode in (0x5D, 0x6D, 0x08):
            session.send(m.Configure(period_us=5000, sensor_mask=0x10F, work_mode=mode, watchdog_ms=0))
        session.run_us(20_000)
    assert [n.reason for n in session.of(m.Nack)] == [m.NackReason.BAD_VALUE] * 3


def test_a_rig_without_the_imus_the_pose_needs_gets_no_onboard_rows(built, tmp_path):
    """A 3-RRS with its IMUs on the couplers instead of the cranks: the host's chain cannot run
    it (the cranks' angles are the ones its orientation DK needs), so its generated header has
    no on-board estimators and its firmware refuses rows 5-7 while it still streams row 4."""
    text = (FIRMWARE_DIR.parent.parent / "rigs" / "rrs3_bench.toml").read_text()
    assert text.count('body = "crank') == 3
    path = tmp_path / "rrs3_coupler_imus.toml"
    path.write_text(text.replace('body = "crank', 'body = "coupler'))
    rig = resolve_rig(str(path))
    header = _gen_rig_config().render(rig, EstimatorConfig(), ActuatorParams(), "rrs3_coupler_imus")
    assert "#define RIG_ONBOARD_ESTIMATORS 0" in header and "no IMU on crank1, crank2, crank3" in header
    (tmp_path / "fw").mkdir()
    image = build_rig_image("rrs3_bench", tmp_path / "fw", header)
    rows = {r.label: r for r in rows_for_rig(rig)}
    for label in ("5a", "6c", "7"):
        with pytest.raises(RowRefused):
            measure_mode(rig, image, rows[label], samples=5, seed=1)
    assert measure_mode(rig, image, rows["4"], samples=5, seed=1).sample_message == "SAMPLE"


def test_the_limits_estimators_rs3_copies_are_the_hosts():
    """The thresholds estimators_rs3.c copies from the host's private code (observe.MIN_SINE, the
    Newton system's singular determinant, the vertical-legs limit of the height, complete_pose's
    null-vector scale) are the host's."""
    source = (FIRMWARE_DIR / "estimators_rs3.c").read_text()
    defined = {name: float(value) for name, value in re.findall(r"#define (\w+) ([0-9.e+-]+)f\b", source)}
    assert defined["MIN_SINE"] == observe.MIN_SINE
    nr = inspect.getsource(_rs3_forward.DirectKinematicsRS._nr_angles)
    height = inspect.getsource(_rs3_forward.DirectKinematicsRS.forward_orientation)
    complete = inspect.getsource(_rs3.ThreeLegRS.complete_pose)
    assert float(re.search(r"np\.abs\(det\) > ([0-9.e+-]+) \* scale", nr).group(1)) == defined["NR_SINGULAR_LIMIT"]
    assert float(re.search(r"ss > ([0-9.e+-]+)\)", height).group(1)) == defined["HEIGHT_SINE2_LIMIT"]
    assert float(re.search(r"scale > ([0-9.e+-]+) \*", complete).group(1)) == defined["NULL_SCALE_LIMIT"]


@pytest.mark.parametrize("name", RIGS)
def test_the_generated_geometry_is_the_kinds(name):
    """The header's geometry and NR start are the kind's (its joints, hinge frames, the leg
    angles of the configuration's initial guess), in float."""
    rig = resolve_rig(name)
    mech = rig.mechanism
    header = _gen_rig_config().render(rig, EstimatorConfig(), ActuatorParams(), name)

    def values(key):
        line = next(l for l in header.splitlines() if l.startswith(f"#define {key} "))
        return np.array([float(v) for v in re.findall(r"(-?[0-9.]+(?:e[+-]?[0-9]+)?)f", line.split(key, 1)[1])])

    assert values("RIG_RS3_BASE_JOINTS_MM") == pytest.approx(mech.base_joints_mm.ravel(), rel=1e-7, abs=1e-9)
    assert values("RIG_RS3_PLATFORM_JOINTS_MM") == pytest.approx(mech.platform_joints_mm.ravel(), rel=1e-7, abs=1e-9)
    legs = [j for j, b in enumerate(mech.bodies) if b.role == "leg"][:3]
    frames = [mech.hinge_frame(j) for j in legs]
    assert values("RIG_RS3_RADIAL") == pytest.approx(np.ravel([F[:, 1] for F in frames]), abs=1e-9)
    assert values("RIG_RS3_AXES") == pytest.approx(np.ravel([F[:, 2] for F in frames]), abs=1e-9)
    guess = EstimatorConfig.for_rig(rig).initial_guess_pose(mech)
    assert values("RIG_RS3_NR_INITIAL_THETA") == pytest.approx(mech.leg_angles(guess), rel=1e-7)
    # the platform triangle's frame and centroid: the pose of the joints at the identity is the identity
    F = values("RIG_RS3_PLATFORM_FRAME").reshape(3, 3)
    assert F @ F.T == pytest.approx(np.eye(3), abs=1e-7)
    p = mech.platform_joints_mm
    assert F[:, 0] == pytest.approx((p[1] - p[0]) / np.linalg.norm(p[1] - p[0]), abs=1e-7)
    assert values("RIG_RS3_PLATFORM_CENTRE_MM") == pytest.approx(p.mean(axis=0), abs=1e-6)
