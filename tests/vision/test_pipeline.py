"""Acceptance figures of the optical pipeline on synthetic trajectories."""

import numpy as np
import pytest

from vision.pipeline import track
from vision.synthetic import Effects, Occlusion, SyntheticCamera, workspace_trajectory


def render(cam, trajectory, times):
    frames, truths = [], []
    for t in times:
        img, truth = cam.render(lambda r, t=t: trajectory(t + np.asarray(r)), float(t))
        frames.append((float(t), img))
        truths.append(truth)
    return frames, truths


def test_pose_error_over_a_full_trajectory_with_noise_blur_and_jpeg(rig, workspace_camera, pose_error):
    # Exposure 4 ms (motion blur), lens blur, read and shot noise, lighting gradient,
    # vignetting, white-balance shift, JPEG q90; 5 s of the workspace at 60 fps.
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects.realistic(), seed=11)
    trajectory = workspace_trajectory(rig, seed=11)
    times = np.arange(300) / 60.0
    frames, truths = render(cam, trajectory, times)
    poses = track(frames, rig, cam.exact_calibration())
    assert poses.counts()["ok"] == len(times)
    err = pose_error(poses.pose, np.array([t.pose for t in truths]))
    rms = np.sqrt((err**2).mean(axis=0))
    assert rms[0] <= 0.1 and rms[1] <= 0.1, rms
    assert rms[2] <= 0.05, rms
    # The trajectory really moves: over a quarter of the workspace in x and in γ.
    span = np.ptp(np.array([t.pose for t in truths]), axis=0)
    assert span[0] > 0.25 * np.ptp(rig.workspace["x_mm"]) and span[2] > 0.25 * np.ptp(rig.workspace["gamma_deg"])
    assert np.all(poses.residual_mm < 0.3)


def test_no_identity_swaps_over_a_trajectory_with_distractors(rig, workspace_camera):
    cam = SyntheticCamera(
        rig,
        camera=workspace_camera(800, 520),
        effects=Effects.realistic(n_distractors=10, link_label_distractor=True),
        seed=12,
    )
    assert sum(kind == "dot" for kind, _ in cam.distractors) >= 2
    trajectory = workspace_trajectory(rig, seed=12)
    times = np.arange(150) / 60.0
    frames, truths = render(cam, trajectory, times)
    poses = track(frames, rig, cam.exact_calibration())
    assert poses.counts()["ok"] == len(times)
    truth_px = np.array([t.markers_px for t in truths])
    # Each labelled marker lies on its own joint's truth (markers are 30+ px apart).
    d = np.hypot(*(poses.markers_px - truth_px).transpose(2, 0, 1))
    assert np.all(d < 0.5), d.max()


def test_occlusion_flags_degraded_with_two_markers_and_invalid_with_fewer(rig, workspace_camera, pose_error):
    occlusions = (
        Occlusion(2, 0.5, 1.0),
        Occlusion(1, 1.5, 1.8),
        Occlusion(3, 1.5, 1.8),
        Occlusion(3, 2.2, 2.6),
    )
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects.realistic(occlusions=occlusions), seed=13)
    trajectory = workspace_trajectory(rig, seed=13)
    times = np.arange(180) / 60.0
    frames, truths = render(cam, trajectory, times)
    poses = track(frames, rig, cam.exact_calibration())
    hidden = np.array([(t.visible_fraction < 0.01).sum() for t in truths])
    assert set(hidden) == {0, 1, 2}
    expected = np.where(hidden == 0, "ok", np.where(hidden == 1, "degraded", "invalid"))
    np.testing.assert_array_equal(poses.quality, expected)
    assert np.all(np.isnan(poses.pose[hidden == 2]))
    # Two markers still fix the pose.
    err = pose_error(poses.pose[hidden == 1], np.array([t.pose for t in truths])[hidden == 1])
    assert np.sqrt((err[:, :2] ** 2).mean()) < 0.2
    assert np.sqrt((err[:, 2] ** 2).mean()) < 0.15
    # After the double occlusion the track is re-acquired at once.
    after = (times >= 1.8) & (times < 2.2)
    assert np.all(poses.quality[after] == "ok")


def test_track_starting_with_a_hidden_marker_acquires_from_the_workspace(rig, workspace_camera, pose_error):
    cam = SyntheticCamera(
        rig, camera=workspace_camera(), effects=Effects.realistic(occlusions=(Occlusion(1, 0.0, 0.2),)), seed=14
    )
    trajectory = workspace_trajectory(rig, seed=14)
    frames, truths = render(cam, trajectory, np.arange(20) / 60.0)
    poses = track(frames, rig, cam.exact_calibration())
    assert list(poses.quality[:12]) == ["degraded"] * 12
    assert list(poses.quality[12:]) == ["ok"] * 8
    err = pose_error(poses.pose, np.array([t.pose for t in truths]))
    assert np.abs(err[:, :2]).max() < 0.5


def test_rolling_shutter_skews_markers_by_their_row_time(rig, workspace_camera):
    line_delay_s = 30e-6
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects(line_delay_s=line_delay_s), seed=1)
    pose = np.array([210.0, 150.0, 25.0])
    rate = np.array([60.0, 0.0, 0.0])  # mm/s along x
    _, truth = cam.render(pose, 0.0, pose_rate=rate)
    # Row v is exposed v·line_delay later, when the platform has moved rate·t further.
    rows = truth.projected_px[:, 1]
    expected_shift_px = rate[0] * rows * line_delay_s / rig.camera.mm_per_px
    np.testing.assert_allclose(truth.markers_px[:, 0] - truth.projected_px[:, 0], expected_shift_px, atol=0.02)
    assert expected_shift_px.max() > 1.0


def test_exposure_blur_centres_a_moving_marker_on_its_mid_exposure_position(rig, workspace_camera):
    exposure_s = 0.012
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects(exposure_s=exposure_s), seed=1)
    still = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects(), seed=1)
    pose = np.array([210.0, 150.0, 25.0])
    rate = np.array([150.0, -80.0, 0.0])  # mm/s: a 2 mm smear during the exposure
    img, truth = cam.render(pose, 0.0, pose_rate=rate)
    img0, _ = still.render(pose, 0.0)
    # Uniform motion: the smeared marker's centroid is its position at mid-exposure (t_s).
    np.testing.assert_allclose(truth.markers_px, truth.projected_px, atol=0.01)
    # ... and the smear is real: a box smear of length L adds L²/12 to the marker's
    # intensity variance along the motion (image v runs along −y).
    direction = np.array([rate[0], -rate[1]]) / np.hypot(rate[0], rate[1])
    smear_px = np.hypot(rate[0], rate[1]) * exposure_s / rig.camera.mm_per_px
    c = np.round(truth.projected_px[0]).astype(int)

    def variance_along_motion(image):
        win = image[c[1] - 20 : c[1] + 21, c[0] - 20 : c[0] + 21].astype(float)
        w = win[..., 2] - win[..., :2].max(axis=2)
        w -= np.median(w[0])  # the plate's own (negative) red weight: keep faint tails
        vv, uu = np.mgrid[-20:21, -20:21]
        s = uu * direction[0] + vv * direction[1]
        mean = (w * s).sum() / w.sum()
        return (w * (s - mean) ** 2).sum() / w.sum()

    added = variance_along_motion(img) - variance_along_motion(img0)
    assert added == pytest.approx(smear_px**2 / 12, rel=0.1)


def test_strong_lighting_gradient_and_a_reddish_white_balance_do_not_break_tracking(rig, workspace_camera, pose_error):
    effects = Effects.realistic(gradient=(0.5, -0.4), vignetting=0.35, white_balance_bgr=(0.85, 1.0, 1.2))
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=effects, seed=15)
    trajectory = workspace_trajectory(rig, seed=15)
    frames, truths = render(cam, trajectory, np.arange(40) / 60.0)
    poses = track(frames, rig, cam.exact_calibration())
    assert poses.counts()["ok"] == 40
    err = pose_error(poses.pose, np.array([t.pose for t in truths]))
    assert np.sqrt((err[:, :2] ** 2).mean()) < 0.1


def test_first_frame_acquisition_in_a_crowded_scene(rig):
    cam = SyntheticCamera(rig, effects=Effects.realistic(n_distractors=40, link_label_distractor=True), seed=16)
    dots = sum(kind == "dot" for kind, _ in cam.distractors)
    assert dots >= 5
    img, truth = cam.render((230.0, 158.0, 40.0), 0.0)
    poses = track([(0.0, img)], rig, cam.exact_calibration())
    assert poses.quality[0] == "ok"
    np.testing.assert_allclose(poses.markers_px[0], truth.markers_px, atol=0.2)
