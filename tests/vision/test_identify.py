import numpy as np
import pytest

from vision.identify import DEGRADED, INVALID, OK, JointTracker

PLATFORM = np.array([[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]])
WORKSPACE = {"x_mm": (185.0, 240.0), "y_mm": (145.0, 160.0), "gamma_deg": (10.0, 46.0)}


def joints(pose_deg):
    x, y, g = pose_deg
    g = np.radians(g)
    R = np.array([[np.cos(g), -np.sin(g)], [np.sin(g), np.cos(g)]])
    return PLATFORM @ R.T + (x, y)


def test_first_frame_labels_shuffled_markers_among_spurious_dots():
    rng = np.random.default_rng(4)
    truth = joints((212.0, 151.0, 27.0))
    spurious = np.array([[120.0, 90.0], [300.0, 260.0], [260.0, 140.0], [150.0, 230.0]])
    cand = np.vstack([truth, spurious])
    order = rng.permutation(len(cand))
    tracker = JointTracker(PLATFORM, workspace=WORKSPACE)
    lab = tracker.update(0.0, cand[order])
    assert lab.quality == OK
    np.testing.assert_allclose(cand[order][lab.candidate_of_joint], truth)
    np.testing.assert_allclose(lab.pose, (212.0, 151.0, 27.0), atol=1e-9)


@pytest.mark.parametrize("gamma_deg", [0.0, 45.0, 135.0, -90.0])
def test_mirror_symmetric_triangle_is_labelled_by_orientation(gamma_deg):
    truth = joints((0.0, 0.0, gamma_deg))
    tracker = JointTracker(PLATFORM)
    lab = tracker.update(0.0, truth[[2, 1, 0]])
    assert list(lab.candidate_of_joint) == [2, 1, 0]
    assert lab.pose[2] == pytest.approx(gamma_deg if gamma_deg > -180 else gamma_deg + 360)


def test_missing_markers_give_degraded_then_invalid_and_tracking_keeps_identities():
    tracker = JointTracker(PLATFORM, workspace=WORKSPACE)
    t = np.arange(60) / 60.0
    poses = np.column_stack([200 + 20 * t, 150 + 5 * t, 20 + 15 * t])
    for i, (ti, p) in enumerate(zip(t, poses)):
        j = joints(p)
        if 20 <= i < 30:
            cand, expect = j[[0, 2]], DEGRADED  # joint 2 hidden
        elif 30 <= i < 35:
            cand, expect = j[[1]], INVALID  # only one marker left
        else:
            cand, expect = j, OK
        lab = tracker.update(ti, cand[::-1])
        assert lab.quality == expect, i
        if expect != INVALID:
            np.testing.assert_allclose(lab.pose, p, atol=1e-9)
            seen = cand[::-1][lab.candidate_of_joint[lab.candidate_of_joint >= 0]]
            np.testing.assert_allclose(seen, j[lab.candidate_of_joint >= 0])
        else:
            assert np.all(np.isnan(lab.pose))


def test_two_markers_without_history_use_the_workspace_or_stay_invalid():
    truth = joints((220.0, 150.0, 30.0))
    inside = JointTracker(PLATFORM, workspace=WORKSPACE).update(0.0, truth[[1, 2]])
    assert inside.quality == DEGRADED
    np.testing.assert_allclose(inside.pose, (220.0, 150.0, 30.0), atol=1e-9)
    # Joints 2 and 3 (the hypotenuse) alone fit a 180°-turned platform just as well;
    # with no workspace to rule that out, the labelling is refused.
    assert JointTracker(PLATFORM).update(0.0, truth[[1, 2]]).quality == INVALID


def test_a_spurious_dot_next_to_a_joint_does_not_steal_its_label():
    tracker = JointTracker(PLATFORM, workspace=WORKSPACE)
    p = np.array([210.0, 150.0, 20.0])
    tracker.update(0.0, joints(p))
    p2 = p + (0.5, 0.2, 0.3)
    j = joints(p2)
    decoy = j[1] + (3.0, 0.0)
    lab = tracker.update(1 / 60, np.vstack([decoy, j[2], j[0], j[1]]))
    assert lab.quality == OK
    assert list(lab.candidate_of_joint) == [2, 3, 1]
