import numpy as np

from vision.pose import fit_rigid_2d

PLATFORM = np.array([[0.0, 0.0], [60.0, 0.0], [0.0, 60.0]])  # Table 1


def place(pose):
    x, y, g = pose
    R = np.array([[np.cos(g), -np.sin(g)], [np.sin(g), np.cos(g)]])
    return PLATFORM @ R.T + (x, y)


def test_fit_recovers_random_poses_exactly():
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-500, 500, (200, 2)), rng.uniform(-np.pi, np.pi, 200)])
    measured = np.array([place(p) for p in poses])
    fitted, residual = fit_rigid_2d(PLATFORM, measured)
    np.testing.assert_allclose(fitted[:, :2], poses[:, :2], atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (fitted[:, 2] - poses[:, 2]))), 0, atol=1e-12)
    assert np.all(residual < 1e-9)


def test_two_points_fix_the_pose_and_a_mirrored_labelling_cannot_fit():
    pose = np.array([210.0, 150.0, np.radians(30.0)])
    pts = place(pose)
    fitted, residual = fit_rigid_2d(PLATFORM, pts, weights=[1, 0, 1])
    np.testing.assert_allclose(fitted, pose, atol=1e-9)
    assert residual < 1e-9
    # Swapping joints 2 and 3 keeps every distance of the isosceles triangle but
    # needs a reflection: a proper rotation leaves a residual of tens of millimetres.
    _, mirrored = fit_rigid_2d(PLATFORM, pts[[0, 2, 1]])
    assert mirrored > 20.0


def test_residual_is_the_rms_of_the_point_misfit():
    rng = np.random.default_rng(3)
    pts = place((0.0, 0.0, 0.4)) + rng.normal(0, 0.1, (3, 2))
    fitted, residual = fit_rigid_2d(PLATFORM, pts)
    x, y, g = fitted
    R = np.array([[np.cos(g), -np.sin(g)], [np.sin(g), np.cos(g)]])
    misfit = PLATFORM @ R.T + (x, y) - pts
    assert residual == np.sqrt((misfit**2).sum(axis=1).mean())
