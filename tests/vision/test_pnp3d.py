"""3-D optical pose by PnP: checked against the synthetic camera's exact truth, against an
independent projection (CameraModel.project_points, not OpenCV's) and against statistics."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tests.vision.spatial_fixtures import camera, random_poses, rig
from vision.accuracy3d import errors_vs_truth
from vision.camera_calibration import CameraCalibration
from vision.identify import DEGRADED, INVALID, OK
from vision.markers3d import MarkerLayout
from vision.pipeline3d import FrameTracker3D, Tracker3DConfig, track3d
from vision.pnp import rms_px, solve_pnp
from vision.synthetic import Effects
from vision.synthetic3d import Capsule, SpatialSyntheticCamera


@pytest.fixture(scope="module")
def layout():
    return MarkerLayout.from_rig(rig())


def test_closed_form_marker_positions_equal_the_mechanism_interface(layout):
    poses = random_poses(20, seed=1)
    generic = rig().mechanism.point_motion(poses[:, None, :], 0 * poses[:, None, :], 0 * poses[:, None, :],
                                           layout.body_index, layout.positions_body_mm)[0]
    assert layout.closed_form
    np.testing.assert_allclose(layout.positions_base(poses), generic, atol=1e-9)
    for p in poses[:5]:
        R, o = layout.body_transform(p)
        np.testing.assert_allclose(layout.pose_from_transform(R, o, layout.workspace_centre), p, atol=1e-12)


def test_no_relabelling_of_the_rig_markers_fits(layout):
    """The layout is neither coplanar nor symmetric: of the 720 labellings of the six markers,
    only the true one reprojects within the tracker's tolerance (so mirrored or turned
    labellings are rejected by their residual)."""
    cam = camera()
    cal = CameraCalibration.from_camera_model(cam)
    tol = Tracker3DConfig().residual_tol_px
    for pose in random_poses(1, seed=2):
        px = cam.project_points(layout.positions_base(pose))
        worst_ok = np.inf
        for perm in itertools.permutations(range(layout.n_markers)):
            sol = solve_pnp(layout.positions_body_mm, px[list(perm)], cal.camera_matrix, cal.dist_coeffs)
            rms = rms_px(layout.positions_body_mm, px[list(perm)], *sol, cal.camera_matrix, cal.dist_coeffs)[0]
            if perm == tuple(range(layout.n_markers)):
                assert rms < 1e-6
            else:
                worst_ok = min(worst_ok, rms)
        assert worst_ok > 3 * tol  # 5 px here at f = 1500 px; twice that at the bench camera's 3000 px


def test_fit_recovers_the_pose_from_exact_projections_with_lens_distortion(layout):
    cam = camera(dist_coeffs=(-0.12, 0.08, 0.0008, -0.0005, 0.0))
    tracker = FrameTracker3D(rig(), CameraCalibration.from_camera_model(cam))
    for pose in random_poses(10, seed=3):
        px = cam.project_points(layout.positions_base(pose))  # the independent projection
        r = tracker.fit_candidates(0.0, px[np.random.default_rng(0).permutation(len(px))])
        assert r.quality == OK and r.n_markers == 6
        np.testing.assert_allclose(r.pose, pose, atol=1e-5)  # OpenCV LM stops at ~1e-6 mm


def test_covariance_matches_the_scatter_of_noisy_fits(layout):
    """σ̂²(JᵀJ)⁻¹ against the empirical covariance of 300 fits with 0.1 px Gaussian noise."""
    cam = camera()
    tracker = FrameTracker3D(rig(), CameraCalibration.from_camera_model(cam))
    pose = random_poses(1, seed=4)[0]
    px = cam.project_points(layout.positions_base(pose))
    rng = np.random.default_rng(5)
    fits = [tracker.fit_candidates(0.0, px + rng.normal(0, 0.1, px.shape)) for _ in range(300)]
    est = np.array([f.pose for f in fits])
    predicted = np.mean([f.covariance for f in fits], axis=0)
    ratio = np.diag(np.cov(est.T)) / np.diag(predicted)
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
    residual = np.array([f.residual_px for f in fits])
    # E[SSR] = σ²(2N − 6): the RMS over 2·6 coordinates → σ·sqrt(6/12)·sqrt(2) per point
    assert 0.9 < np.sqrt(np.mean(residual**2)) / (0.1 * np.sqrt(2 * 6 / 12)) < 1.1


def test_distractor_among_candidates_is_rejected(layout):
    cam = camera()
    tracker = FrameTracker3D(rig(), CameraCalibration.from_camera_model(cam))
    pose = random_poses(1, seed=6)[0]
    px = cam.project_points(layout.positions_base(pose))
    # marker 3 hidden; a red dot sits 6 px from where it would be (inside the pairing gate)
    cand = np.vstack([np.delete(px, 2, axis=0), px[2] + (6.0, 0.0), [[30.0, 40.0]]])
    r = tracker.fit_candidates(0.0, cand)
    assert r.quality == OK and r.n_markers == 5
    np.testing.assert_allclose(r.pose, pose, atol=1e-6)
    assert np.all(np.isnan(r.markers_px[2]))


def test_rendered_sphere_centroid_is_its_projected_centre():
    """Physical invariant of the renderer: a sphere's image centroid lies near its centre's
    projection: perspective shifts it by about (r/Z)² of its offset from the axis (0.005 px
    here) and 3×3 rays per pixel on a 7.5 px radius quantise it by ~0.02 px."""
    cam3 = SpatialSyntheticCamera(rig(), camera=camera())
    for pose in random_poses(3, seed=7):
        _, truth = cam3.render(pose, 0.0)
        assert np.all(truth.visible_fraction == 1.0)
        assert np.max(np.abs(truth.markers_px - truth.projected_px)) < 0.05


def test_synthetic_video_is_tracked_to_its_truth(tmp_path):
    from vision.synthetic3d import load_truth3d, render_video3d, workspace_trajectory3d

    model = camera(dist_coeffs=(-0.05, 0.0, 0.0, 0.0, 0.0))
    cam3 = SpatialSyntheticCamera(rig(), camera=model, effects=Effects.realistic(n_distractors=3, jpeg_quality=None), seed=3)
    path = tmp_path / "v.avi"
    render_video3d(cam3, path, np.arange(24) / 60.0, workspace_trajectory3d(rig(), seed=3))
    track = track3d(path, rig(), cam3.exact_calibration())
    truth = load_truth3d(str(path) + ".truth.json")
    assert track.counts()["ok"] == 24
    e = errors_vs_truth(track, truth, MarkerLayout.from_rig(rig()))
    # f = 1500 px here (half the bench camera's): about twice the bench's figures
    assert e["position_rms_mm"] < 0.25 and e["orientation_rms_deg"] < 0.12
    assert e["label_swap_frames"] == 0
    # the reported σ explains the error: no frame is off by more than 5 σ in any coordinate
    true_pose = MarkerLayout.from_rig(rig()).from_edge(np.column_stack([truth[k] for k in track.edge_names]))
    z = np.abs(track.pose - true_pose) / np.sqrt(np.diagonal(track.covariance, axis1=1, axis2=2))
    assert np.max(z) < 5.0


def test_hidden_markers_make_frames_degraded_then_invalid(layout):
    """Fewer than 4 markers: degraded while the prediction fixes the pose (3 visible), invalid
    with 2; the occluders are capsules between the camera and the markers."""
    model = camera()
    pose = random_poses(1, seed=8)[0]
    pts = layout.positions_base(pose)

    centre = -model.R_cam_base.T @ model.t_cam_base_mm

    def over(k, t0, t1):
        p = pts[k] + 0.1 * (centre - pts[k])  # on the line of sight, 10 % of the way to the camera
        return Capsule(tuple(p - (12, 0, 0)), tuple(p + (12, 0, 0)), 10.0, t0, t1)

    occluders = tuple(over(k, 0.1, 1.0) for k in (0, 1, 2)) + (over(3, 0.15, 1.0),)
    cam3 = SpatialSyntheticCamera(rig(), camera=model, occluders=occluders)
    frames = [cam3.render(pose, t) for t in (0.0, 0.05, 0.1, 0.15)]
    assert [int(np.sum(f[1].visible_fraction > 0)) for f in frames] == [6, 6, 3, 2]
    track = track3d([(t, f[0]) for t, f in zip((0.0, 0.05, 0.1, 0.15), frames)], rig(), cam3.exact_calibration())
    assert list(track.quality) == [OK, OK, DEGRADED, INVALID]
    np.testing.assert_allclose(track.pose[2, :3], pose[:3], atol=0.5)
    assert np.all(np.isnan(track.pose[3]))


def test_a_corrupt_frame_is_invalid_and_the_track_continues(layout):
    model = camera()
    cam3 = SpatialSyntheticCamera(rig(), camera=model)
    pose = random_poses(1, seed=9)[0]
    frames = [(0.0, cam3.render(pose, 0.0)[0]), (1 / 60, b"\xff\xd8\xff\xe0 truncated"), (2 / 60, cam3.render(pose, 2 / 60)[0])]
    track = track3d(frames, rig(), cam3.exact_calibration())
    assert list(track.quality) == [OK, INVALID, OK]
    assert [i for i, _ in track.unreadable] == [1]
    np.testing.assert_allclose(track.pose[2, :3], pose[:3], atol=0.3)


def test_render_jpeg_takes_the_sessions_edge_units_and_records_its_truth(layout):
    """What `hil run --camera synthetic` records for a spatial rig: a JPEG of the SIM_TRUTH pose
    (mm, deg) and a truth message keyed by the edge names; the frame tracks back to the pose."""
    cam3 = SpatialSyntheticCamera(rig(), camera=camera())
    pose = random_poses(1, seed=13)[0]
    jpeg, truth = cam3.render_jpeg(layout.to_edge(pose), 0.5)
    msg = truth.to_dict()
    np.testing.assert_allclose([msg[k] for k in layout.edge_names], layout.to_edge(pose), atol=1e-12)
    track = track3d([(0.5, jpeg)], rig(), cam3.exact_calibration())
    assert track.quality[0] == OK
    np.testing.assert_allclose(track.pose[0, :3], pose[:3], atol=0.3)
