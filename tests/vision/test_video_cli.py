"""Video files through OpenCV, corrupted files, and the `hil vision` commands."""

import csv
import json
import shutil

import cv2

import numpy as np
import pytest

from hil.cli import main
from vision.pipeline import read_pose_csv, track
from vision.synthetic import Effects, SyntheticCamera, workspace_trajectory
from vision.synthetic_video import load_truth, render_video
from vision.video import VideoReader


@pytest.fixture(scope="module")
def videos(rig, workspace_camera, tmp_path_factory):
    """The same 90-frame synthetic trajectory as mp4v and as MJPG."""
    out = tmp_path_factory.mktemp("videos")
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects.realistic(), seed=21)
    trajectory = workspace_trajectory(rig, seed=21)
    times = np.arange(90) / 60.0
    paths = {"MJPG": out / "clip.avi", "mp4v": out / "clip.mp4"}
    render_video(cam, paths["MJPG"], times, trajectory, fourcc="MJPG")
    # The mp4v copy is a transcode of the same frames, with the same truth and timestamps.
    writer = cv2.VideoWriter(str(paths["mp4v"]), cv2.VideoWriter_fourcc(*"mp4v"), 60.0, cam.camera.image_size)
    for frame in VideoReader(paths["MJPG"]):
        writer.write(frame.image)
    writer.release()
    for suffix in (".truth.json", ".timestamps.csv"):
        shutil.copy(str(paths["MJPG"]) + suffix, str(paths["mp4v"]) + suffix)
    return cam, paths


def corrupt(src, dst, start_fraction=0.5, length_fraction=0.03, seed=0):
    """Overwrite a stretch of the file with random bytes (a really damaged file)."""
    data = bytearray(src.read_bytes())
    a = int(len(data) * start_fraction)
    n = int(len(data) * length_fraction)
    data[a : a + n] = np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()
    dst.write_bytes(bytes(data))


@pytest.mark.parametrize("fourcc", ["mp4v", "MJPG"])
def test_video_round_trip_keeps_the_pose_accuracy(rig, videos, fourcc, pose_error):
    cam, paths = videos
    poses = track(paths[fourcc], rig, cam.exact_calibration())
    truth = load_truth(paths[fourcc].with_name(paths[fourcc].name + ".truth.json"))
    assert len(poses) == 90 and poses.counts()["ok"] == 90
    np.testing.assert_allclose(poses.t_s, truth["t_s"], atol=1e-9)  # from the timestamps file
    err = pose_error(poses.pose, np.column_stack([truth["x_mm"], truth["y_mm"], truth["gamma_deg"]]))
    # mp4v at OpenCV's default bitrate smears more than JPEG q90, hence a looser bound.
    assert np.sqrt((err[:, :2] ** 2).mean()) < 0.15
    assert np.sqrt((err[:, 2] ** 2).mean()) < 0.1


@pytest.mark.parametrize("fourcc", ["mp4v", "MJPG"])
def test_corrupt_frames_are_counted_and_the_rest_still_tracked(rig, videos, tmp_path, fourcc, pose_error):
    cam, paths = videos
    damaged = tmp_path / paths[fourcc].name
    corrupt(paths[fourcc], damaged)
    out = tmp_path / "poses.csv"
    # No timestamps file next to the damaged copy: times come from the container.
    code = main(["vision", "track", str(damaged), "--rig", "planar_3rpr_paper", "--calibration",
                 str(_save_cal(cam, tmp_path)), "--out", str(out), "--json"])
    assert code == 0
    poses = read_pose_csv(out)
    assert poses["t_s"].size == 90  # one row per frame, the lost ones included
    bad = poses["quality"] != "ok"
    # An mp4v stream is damaged until its next key frame (OpenCV writes one every 12).
    assert 1 <= bad.sum() <= 15
    assert not bad[:40].any() and not bad[-30:].any()
    # Frames after the damage keep their own timestamps and poses.
    truth = load_truth(paths[fourcc].with_name(paths[fourcc].name + ".truth.json"))
    np.testing.assert_allclose(poses["t_s"], truth["t_s"], atol=1e-3)
    est = np.column_stack([poses["x_mm"], poses["y_mm"], poses["gamma_deg"]])
    err = pose_error(est, np.column_stack([truth["x_mm"], truth["y_mm"], truth["gamma_deg"]]))
    # mp4v frames predicted from a damaged reference decode "successfully" until the next
    # key frame, showing markers partly where they were; their rigid-fit residual is
    # several times the clean frames', which is how the CSV exposes them.
    clean_residual = np.median(poses["residual_mm"][~bad])
    suspect = ~bad & (poses["residual_mm"] > 5 * clean_residual)
    assert suspect.sum() <= 12
    assert np.abs(err[~bad & ~suspect, :2]).max() < 0.25


def _save_cal(cam, tmp_path):
    path = tmp_path / "exact.json"
    cam.exact_calibration().save(path)
    return path


def test_truncated_video_reports_the_missing_frames(rig, videos, tmp_path):
    cam, paths = videos
    src = paths["MJPG"]
    cut = tmp_path / "cut.avi"
    cut.write_bytes(src.read_bytes()[: int(src.stat().st_size * 0.6)])
    reader = VideoReader(cut, fps=60.0)
    frames = list(reader)
    # The AVI index is lost with the file's end, so the frames are found by scanning.
    good = [f for f in frames if f.image is not None]
    assert 40 <= len(good) <= 56
    assert all(f.image.shape == (400, 640, 3) for f in good)
    assert [f.index for f in frames] == list(range(len(frames)))


def test_unreadable_video_is_a_clear_error(tmp_path, capsys):
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\x00" * 1000)
    code = main(["vision", "track", str(junk), "--rig", "planar_3rpr_paper", "--mm-per-px", "0.36",
                 "--origin-px", "0", "0", "--out", str(tmp_path / "p.csv")])
    assert code == 2
    assert "junk.mp4" in capsys.readouterr().err


def test_render_calibrate_track_from_the_command_line(tmp_path, capsys):
    video = tmp_path / "demo.avi"
    board = tmp_path / "board.png"
    cal = tmp_path / "cal.json"
    poses = tmp_path / "poses.csv"
    assert main(["vision", "render", str(video), "--rig", "planar_3rpr_paper", "--duration", "0.5", "--seed", "4",
                 "--distractors", "4", "--k1", "-0.05", "--tilt-deg", "2", "-1", "--resolution", "800", "600",
                 "--checkerboard", str(board),
                 "--board-origin-mm", "80", "70", "--no-progress"]) == 0
    assert main(["vision", "calibrate", "--checkerboard", str(board), "--board", "9x6", "--square-mm", "20",
                 "--board-origin-mm", "80", "70", "--out", str(cal)]) == 0
    capsys.readouterr()
    assert main(["vision", "track", str(video), "--rig", "planar_3rpr_paper", "--calibration", str(cal),
                 "--out", str(poses), "--truth", str(video) + ".truth.json", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 30 and summary["quality"]["ok"] == 30
    assert summary["error_vs_truth"]["rms_x_mm"] < 0.1 and summary["error_vs_truth"]["rms_gamma_deg"] < 0.1
    with open(poses) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t_s", "x_mm", "y_mm", "gamma_deg", "quality", "residual_mm"]
    assert len(rows) == 31


def test_simple_scale_calibration_from_the_command_line(rig, videos, tmp_path, capsys):
    cam, paths = videos
    # The test camera is square to the plane and distortion-free: a pure scale and origin.
    origin = cam.camera.project_plane(np.array([0.0, 0.0]))
    out = tmp_path / "p.csv"
    assert main(["vision", "track", str(paths["MJPG"]), "--rig", "planar_3rpr_paper", "--mm-per-px",
                 str(rig.camera.mm_per_px), "--origin-px", str(origin[0]), str(origin[1]), "--fps", "60",
                 "--out", str(out), "--truth", str(paths["MJPG"]) + ".truth.json", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["timestamps"] == "--fps 60"
    assert summary["error_vs_truth"]["rms_x_mm"] < 0.05


def test_recorded_jpeg_frames_track_like_decoded_arrays(rig, workspace_camera):
    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects.realistic(), seed=22)
    trajectory = workspace_trajectory(rig, seed=22)
    frames = []
    for t in np.arange(20) / 60.0:
        jpeg, _ = cam.render_jpeg(lambda r, t=t: trajectory(t + np.asarray(r)), float(t))
        frames.append((float(t), jpeg))
    frames.insert(10, (10.5 / 60.0, b"\xff\xd8 not really a jpeg"))
    from_bytes = track(frames, rig, cam.exact_calibration())
    assert len(from_bytes) == 21 and from_bytes.unreadable[0][0] == 10
    from vision.avi_mjpeg import decode_jpeg

    arrays = [(t, decode_jpeg(b)[0]) for t, b in frames]
    from_arrays = track(arrays, rig, cam.exact_calibration())
    np.testing.assert_array_equal(from_bytes.pose, from_arrays.pose)
    assert list(from_bytes.quality).count("ok") == 20


def test_calibrate_from_a_points_file_and_in_scale_mode(tmp_path, capsys):
    from vision.calibration import Calibration
    from vision.camera import CameraModel

    cam = CameraModel.looking_at_plane(1280, 960, 0.36, (170.0, 150.0), 1000.0, tilt_x_deg=5.0, tilt_y_deg=2.0)
    mm = np.stack(np.meshgrid(np.linspace(40, 300, 6), np.linspace(20, 280, 5)), -1).reshape(-1, 2)
    px = cam.project_plane(mm)
    points = tmp_path / "points.csv"
    with open(points, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["u_px", "v_px", "x_mm", "y_mm"])
        w.writerows(np.column_stack([px, mm]).tolist())
    out = tmp_path / "cal.json"
    assert main(["vision", "calibrate", "--points", str(points), "--no-distortion", "--out", str(out)]) == 0
    assert "homography from 30 points" in capsys.readouterr().out
    cal = Calibration.load(out)
    np.testing.assert_allclose(cal.px_to_mm(cam.project_plane(np.array([[123.0, 234.0]]))), [[123.0, 234.0]], atol=1e-6)
    assert main(["vision", "calibrate", "--mm-per-px", "0.36", "--origin-px", "10", "900", "--out", str(out)]) == 0
    np.testing.assert_allclose(Calibration.load(out).px_to_mm([[110.0, 800.0]]), [[36.0, 36.0]])
    bad = tmp_path / "bad.csv"
    bad.write_text("u,v\n1,2\n")
    assert main(["vision", "calibrate", "--points", str(bad), "--out", str(out)]) == 2
    assert "bad.csv" in capsys.readouterr().err


def test_render_to_mcap_and_track_the_recorded_frames(rig, tmp_path, capsys, pose_error):
    from mcap.reader import make_reader

    from vision.camera import CameraModel

    out = tmp_path / "frames.mcap"
    assert main(["vision", "render", str(out), "--rig", "planar_3rpr_paper", "--duration", "0.4", "--seed", "6",
                 "--resolution", "800", "600", "--no-progress"]) == 0
    with open(out, "rb") as fh:
        truth = [json.loads(m.data) for _, _, m in make_reader(fh).iter_messages(topics=["/camera/truth"])]
    assert len(truth) == 24
    cal = tmp_path / "cal.json"
    camera = CameraModel.from_rig(rig, width_px=800, height_px=600)
    SyntheticCamera(rig, camera=camera).exact_calibration().save(cal)
    capsys.readouterr()
    poses_csv = tmp_path / "p.csv"
    assert main(["vision", "track", str(out), "--rig", "planar_3rpr_paper", "--calibration", str(cal),
                 "--out", str(poses_csv), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["timestamps"] == "MCAP /camera/image"
    poses = read_pose_csv(poses_csv)
    np.testing.assert_allclose(poses["t_s"], [t["t_us"] * 1e-6 for t in truth], atol=1e-9)
    est = np.column_stack([poses["x_mm"], poses["y_mm"], poses["gamma_deg"]])
    err = pose_error(est, np.array([[t["x_mm"], t["y_mm"], t["gamma_deg"]] for t in truth]))
    assert np.all(poses["quality"] == "ok")
    assert np.sqrt((err[:, :2] ** 2).mean()) < 0.1
