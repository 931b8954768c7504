"""The 6-UPS firmware's on-board work (Table 2 rows 5-7 for the kind, estimators_6ups.c) in
single precision matches the host's chain (hil.core.estimation, double precision) on the same
raw samples: the 14 body angles of each filter, the orientation-based pose over all six legs
(the kind's forward_orientation) and the Newton-Raphson pose on the six lengths."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest

from firmware_proto import messages as m
from hil.core.estimation.config import EstimatorConfig
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import VirtualBoard

from .conftest import BOOT_US, BoardSession, FIRMWARE_DIR, angle_diff_deg, build_rig_image, onboard_and_host, pose_deg

pytestmark = pytest.mark.firmware

RIG = "stewart_6ups_bench"
FILTER_OF = {0x6A: "accel", 0x6B: "complementary", 0x6C: "kalman", 7: "kalman"}
# float32 keeps the angles within ~1e-5 deg of the host's (ups_angle.h, the filters). The
# orientation-based pose amplifies that by its conditioning: the yaw comes from the legs' small
# lateral tilts, a few 1e-3 deg and 1e-3 mm at most (raw angles, the noisiest input).
ANGLE_TOL_DEG = 2e-4
POSE_TOL_MM = 5e-3
POSE_TOL_DEG = 1e-2
# three Newton steps from the previous sample's pose reach the float32 floor of the lengths
NR_TOL_MM = 1e-3
NR_TOL_DEG = 1e-3


@pytest.fixture(scope="module")
def firmware(built, tmp_path_factory):
    """The 6-UPS image, built from its generated rig_config.h into a scratch directory."""
    return build_rig_image(RIG, tmp_path_factory.mktemp("six_ups_onboard"))


def _session(firmware, mode: int, duration_us: float):
    """A stream of `mode` while the six legs move 3 mm apart (alternately out and in)."""
    rig = resolve_rig(RIG)
    with VirtualBoard(rig, firmware, seed=5) as board:
        session = BoardSession(board)
        session.run_us(BOOT_US)
        targets = [length + (-3.0 if k % 2 else 3.0) for k, length in enumerate(board.plant.state.lengths_mm)]
        session.send(m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)))
        frames = session.stream(mode=mode, period_us=20_000, duration_us=duration_us, sensor_mask=0x17F)
    assert not session.of(m.Nack)
    return onboard_and_host(rig, session, frames, mode, FILTER_OF[mode], 14)


@pytest.mark.parametrize("mode", [0x6A, 0x6B, 0x6C], ids=lambda v: f"{v:x}")
def test_onboard_angles_and_orientation_pose_match_the_host(firmware, mode):
    est, angles, pose = _session(firmware, mode, 300_000)
    assert np.all(np.isfinite(angles))
    assert angle_diff_deg(angles, est.angle_deg).max() < ANGLE_TOL_DEG
    host = pose_deg(est.pose["lls_123456"])  # the configuration's fullest leg set: all six legs
    assert np.all(np.isfinite(host)) and np.all(np.isfinite(pose))
    assert np.abs(pose[:, :3] - host[:, :3]).max() < POSE_TOL_MM
    assert angle_diff_deg(pose[:, 3:], host[:, 3:]).max() < POSE_TOL_DEG
    # the legs moved: the comparison covers changing poses, not one repeated sample
    assert np.ptp(host[:, 5]) > 0.05 or np.ptp(host[:, 2]) > 0.2


def test_onboard_newton_raphson_with_fixed_iterations_matches_the_host(firmware):
    est, angles, pose = _session(firmware, 7, 500_000)  # the first sample takes the 20 initial iterations
    assert np.all(np.isnan(angles))  # row 7 reads lengths only
    assert est.nr_converged.all()
    host = pose_deg(est.pose["nr"])
    assert np.abs(pose[:, :3] - host[:, :3]).max() < NR_TOL_MM
    assert angle_diff_deg(pose[:, 3:], host[:, 3:]).max() < NR_TOL_DEG


def test_generated_constants_follow_the_host_kind():
    """The limits estimators_6ups.c and estimators_6ups_pose.c copy from the host (they are private to the kind there)
    and the length scale the generator recomputes are the host's."""
    from hil.core.kinematics import _stewart_6ups_terms as terms
    from hil.core.estimation import observe

    source = "\n".join((FIRMWARE_DIR / name).read_text() for name in ("estimators_6ups.c", "estimators_6ups_pose.c"))
    defined = {name: float(value) for name, value in re.findall(r"#define (\w+) ([0-9.e+-]+)[fu]?\b", source)}
    assert defined["RANK_LIMIT"] == terms._RANK_LIMIT
    assert defined["PIVOT_LIMIT"] == terms._PIVOT_LIMIT
    assert defined["SECULAR_STEPS"] == terms._SECULAR_STEPS
    assert defined["MIN_SINE"] == observe.MIN_SINE
    rig = resolve_rig(RIG)
    sys.path.insert(0, str(FIRMWARE_DIR))
    try:
        import gen_rig_config
    finally:
        sys.path.remove(str(FIRMWARE_DIR))
    from hil.devices.emulator.plant import ActuatorParams

    header = gen_rig_config.render(rig, EstimatorConfig(), ActuatorParams(), RIG)
    line = next(l for l in header.splitlines() if l.startswith("#define RIG_UPS_CHAR_MM"))
    assert float(line.split()[-1].rstrip("f")) == pytest.approx(rig.mechanism._char_mm, rel=1e-8)


def _header_array(header: str, name: str) -> np.ndarray:
    line = next(l for l in header.splitlines() if l.startswith(f"#define {name} "))
    return np.array([float(v) for v in re.findall(r"(-?[0-9.]+(?:e[+-]?[0-9]+)?)f", line.split(name, 1)[1])])


def test_generated_leg_constants_are_exact_zeros_and_ones_where_the_geometry_has_them():
    """estimators_6ups.c skips products with constants that are exactly 0 or +-1 (and takes the
    horizontal-first-axis form of u2 when up_x = 0), so the generator must emit those exactly
    and every other entry as the host's double in float: checked against observe.ujoint_frame."""
    from hil.core.estimation.observe import ujoint_frame
    from hil.devices.emulator.plant import ActuatorParams

    rig = resolve_rig(RIG)
    sys.path.insert(0, str(FIRMWARE_DIR))
    try:
        import gen_rig_config
    finally:
        sys.path.remove(str(FIRMWARE_DIR))
    header = gen_rig_config.render(rig, EstimatorConfig(), ActuatorParams(), RIG)
    mech = rig.mechanism
    legs = [b for b in mech.bodies if b.role == "leg"]
    up = -np.asarray(rig.gravity_base, dtype=float) / np.linalg.norm(rig.gravity_base)
    obs = _header_array(header, "RIG_UPS_LEG_OBSERVATION").reshape(len(legs), 8)
    frames = _header_array(header, "RIG_UPS_LEG_FRAMES").reshape(len(legs), 9)
    snapped = 0
    for k, body in enumerate(legs):
        U, L = ujoint_frame(mech, body.leg)
        up_u = U.T @ up
        beta = np.arctan2(up_u[2], up_u[1])
        expected = np.concatenate([up_u, [np.cos(beta), np.sin(beta)], (U @ L).ravel()])
        emitted = np.concatenate([obs[k, :3], obs[k, 5:7], frames[k]])
        for want, got in zip(expected, emitted):
            exact = [e for e in (0.0, 1.0, -1.0) if abs(want - e) < 1e-12]
            if exact:
                assert got == exact[0]
                snapped += want != exact[0]
            else:
                assert got == pytest.approx(want, rel=1e-7, abs=1e-9)
    # the bench rig's U joints have a horizontal first axis: up_x = 0 exactly, cos(beta) = 6e-17 in
    # double, so the on-board tests above run the fast form and the snap is exercised
    assert np.all(obs[:, 0] == 0.0) and snapped > 0
