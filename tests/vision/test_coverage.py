import numpy as np
import pytest

from vision.camera import CameraModel
from vision.coverage import disc_image_ellipse, ellipse_coverage


def brute_force(centre, Q, row0, col0, shape, n=200):
    """Coverage by n×n point sampling of each pixel (slow, independent)."""
    s = (np.arange(n) + 0.5) / n - 0.5
    out = np.zeros(shape)
    for i in range(shape[0]):
        for j in range(shape[1]):
            du = (col0 + j + s)[None, :] - centre[0]
            dv = (row0 + i + s)[:, None] - centre[1]
            q = Q[0, 0] * du * du + 2 * Q[0, 1] * du * dv + Q[1, 1] * dv * dv
            out[i, j] = (q <= 1).mean()
    return out


def test_coverage_matches_brute_force_sampling_of_an_ellipse():
    centre = np.array([5.37, 4.81])
    Q = np.array([[1 / 9.0, 0.02], [0.02, 1 / 5.0]])
    r0, c0, cov = ellipse_coverage(centre, Q)
    ref = brute_force(centre, Q, r0, c0, cov.shape)
    # Point sampling with 200² samples resolves coverage to ~1/200 on edge pixels.
    assert np.max(np.abs(cov - ref)) < 6e-3
    assert np.abs(cov - ref).mean() < 1e-3


@pytest.mark.parametrize("radius, pixelisation_px", [(1.3, 0.05), (4.0, 0.01), (8.7, 0.005)])
def test_coverage_integrates_to_the_exact_area_and_centroid(radius, pixelisation_px):
    rng = np.random.default_rng(1)
    for _ in range(20):
        centre = rng.uniform(10, 11, 2)
        a, b = radius * rng.uniform(0.7, 1.3, 2)
        t = rng.uniform(0, np.pi)
        R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        Q = R @ np.diag([1 / a**2, 1 / b**2]) @ R.T
        r0, c0, cov = ellipse_coverage(centre, Q)
        assert cov.sum() == pytest.approx(np.pi * a * b, rel=1e-12)
        ii, jj = np.mgrid[r0 : r0 + cov.shape[0], c0 : c0 + cov.shape[1]]
        # Putting each pixel's share at its centre misplaces the centroid by the
        # pixelisation error only, which shrinks with the marker's size.
        u = (cov * jj).sum() / cov.sum()
        v = (cov * ii).sum() / cov.sum()
        assert np.hypot(u - centre[0], v - centre[1]) < pixelisation_px


def test_disc_images_to_the_conic_of_its_projected_outline():
    cam = CameraModel.looking_at_plane(640, 480, 0.36, (100.0, 50.0), 800.0, tilt_x_deg=12.0, tilt_y_deg=-7.0)
    H = cam.plane_to_undistorted
    centre_px, Q = disc_image_ellipse(H, (120.0, 70.0), 3.0)
    a = np.linspace(0, 2 * np.pi, 50)
    outline = np.column_stack([120 + 3 * np.cos(a), 70 + 3 * np.sin(a)])
    px = cam.project_plane(outline)
    d = px - centre_px
    q = np.einsum("ni,ij,nj->n", d, Q, d)
    np.testing.assert_allclose(q, 1.0, atol=1e-9)
    # Under perspective the ellipse centre is not the image of the disc centre, but close.
    assert 0 < np.hypot(*(centre_px - cam.project_plane(np.array([120.0, 70.0])))) < 0.01
