"""Bad inputs of the 3-D optical commands (`hil vision track|calibrate|render` on a spatial
rig): calibration files with missing keys, wrong shapes or NaN, a calibration from another
camera size, a planar calibration, wrong board dimensions, missing and corrupt images, and
rig files with too few, duplicate, overlapping or non-finite markers."""

from __future__ import annotations

import functools
import json
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

from tests.badinput.conftest import RIGS, Case, check_case, parametrize
from tests.vision.spatial_fixtures import H, W, camera, random_poses, rig
from vision.board import calibration_views, render_board
from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration
from vision.synthetic3d import SpatialSyntheticCamera, render_video3d

RIG = "stewart_6ups_bench"
BOARD = ["--board", "17x12", "--square-mm", "20", "--board-origin-mm", "-180", "-130"]


@functools.cache
def _assets() -> Path:
    """Rendered once per session: a 3-frame 640x480 video, its exact calibration, one for a
    1280x960 camera, and four board views plus a board on the base plate."""
    folder = Path(tempfile.mkdtemp(prefix="hil-badinput-vision3d-"))
    model = camera()
    cam3 = SpatialSyntheticCamera(rig(), camera=model)
    pose = random_poses(1, seed=0)[0]
    render_video3d(cam3, folder / "small.avi", np.arange(3) / 60.0, lambda t: pose + 0 * np.asarray(t)[..., None])
    CameraCalibration.from_camera_model(model).save(folder / "cal.json")
    CameraCalibration.from_camera_model(CameraModel.looking_at_plane(1280, 960, 0.4, distance_mm=1200.0)).save(folder / "cal1280.json")
    (folder / "views").mkdir()
    for i, view in enumerate(calibration_views(W, H, 1500.0, (-0.1, 0, 0, 0, 0), (0.0, 0.0), 4, distance_mm=1150.0,
                                               max_tilt_deg=25.0, seed=1)):
        cv2.imwrite(str(folder / "views" / f"view_{i}.png"), render_board(view, (-180.0, -130.0), 20.0, (17, 12))[0])
        if i == 0:
            cv2.imwrite(str(folder / "small_view.png"), cv2.resize(render_board(view, (-180.0, -130.0), 20.0, (17, 12))[0], (320, 240)))
    cv2.imwrite(str(folder / "plate.png"), render_board(model, (-180.0, -130.0), 20.0, (17, 12))[0])
    return folder


def _copy(*names):
    def setup(tmp: Path):
        for name in names:
            src = _assets() / name
            if src.is_dir():
                shutil.copytree(src, tmp / name)
            else:
                shutil.copy(src, tmp / name)
            if name == "small.avi":
                for side in ("small.avi.timestamps.csv",):
                    shutil.copy(_assets() / side, tmp / side)
    return setup


def _calibration(edit, name="cal_bad.json", raw=False):
    def setup(tmp: Path):
        _copy("small.avi")(tmp)
        doc = json.loads((_assets() / "cal.json").read_text())
        edit(doc)
        (tmp / name).write_text(json.dumps(doc) if not raw else edit(None))
    return setup


def _rig(edit):
    def setup(tmp: Path):
        _copy("small.avi", "cal.json")(tmp)
        (tmp / "rig.toml").write_text(edit((RIGS / f"{RIG}.toml").read_text()))
    return setup


CALIB = ["vision", "calibrate", "--views", "views", "--extrinsics", "plate.png"] + BOARD


def _markers(rows, header="name,x_mm,y_mm,z_mm"):
    def setup(tmp: Path):
        _copy("views", "plate.png")(tmp)
        (tmp / "m.csv").write_text(f"{header}\n{rows}")
    return setup


def _drop(key):
    return lambda d: d.pop(key)


def _set(key, value):
    return lambda d: d.__setitem__(key, value)


TRACK = ["vision", "track", "small.avi", "--rig", RIG, "--out", "poses.csv", "--no-progress"]

CASES = [
    Case("calibration missing tvec", TRACK + ["--calibration", "cal_bad.json"], "hil: error: cal_bad.json: missing key 'tvec'",
         setup=_calibration(_drop("tvec"))),
    Case("calibration missing camera_matrix", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: missing key 'camera_matrix'", setup=_calibration(_drop("camera_matrix"))),
    Case("camera_matrix 2x3", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'camera_matrix' must be a 3x3 matrix, got shape [2, 3]",
         setup=_calibration(lambda d: d.__setitem__("camera_matrix", d["camera_matrix"][:2]))),
    Case("camera_matrix not numbers", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'camera_matrix' must be a 3x3 matrix of numbers",
         setup=_calibration(_set("camera_matrix", [["a", 0, 0], [0, 1, 0], [0, 0, 1]]))),
    Case("camera_matrix negative focal", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'camera_matrix' must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
         setup=_calibration(_set("camera_matrix", [[-1500, 0, 320], [0, 1500, 240], [0, 0, 1]]))),
    Case("dist_coeffs 3 values", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'dist_coeffs' must be 5 numbers k1, k2, p1, p2, k3, got shape [3]",
         setup=_calibration(_set("dist_coeffs", [0, 0, 0]))),
    Case("rvec NaN", TRACK + ["--calibration", "cal_bad.json"], "hil: error: cal_bad.json: key 'rvec' has a non-finite number",
         setup=_calibration(lambda d: d["rvec"].__setitem__(1, float("nan")))),
    Case("tvec 2 values", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'tvec' must be 3 numbers (mm), got shape [2]", setup=_calibration(_set("tvec", [0, 0]))),
    Case("image_size fractional", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'image_size' must be whole pixels [width, height], got [640.5, 480]",
         setup=_calibration(_set("image_size", [640.5, 480]))),
    Case("wrong format", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'format' must be 'hil-vision-camera/1' or 'hil-vision-calibration/1', got 'camera/0'",
         setup=_calibration(_set("format", "camera/0"))),
    Case("std_intrinsics not a number", TRACK + ["--calibration", "cal_bad.json"],
         "hil: error: cal_bad.json: key 'std_intrinsics' must map fx, fy, cx, cy, k1, k2, p1, p2, k3 to standard "
         "deviations (non-negative numbers or null)",
         setup=_calibration(_set("std_intrinsics", {"k2": "0.01"}))),
    Case("calibration not JSON", TRACK + ["--calibration", "cal_bad.json"],
         "re:hil: error: cal_bad.json: not a JSON calibration file \\(.*\\)",
         setup=_calibration(lambda d: "{ camera_matrix" if d is None else None, raw=True)),
    Case("calibration of another camera size", TRACK + ["--calibration", "cal1280.json"],
         "hil: error: small.avi: frames are 640x480 px but the calibration cal1280.json is for 1280x960 px (another camera or resolution)",
         setup=_copy("small.avi", "cal1280.json")),
    Case("planar calibration for a spatial rig", TRACK + ["--calibration", "planar.json"],
         "hil: error: planar.json: a planar (scale) calibration cannot give a 3-D pose; calibrate the camera with hil vision calibrate --views",
         setup=lambda tmp: (_copy("small.avi")(tmp), (tmp / "planar.json").write_text(json.dumps(
             {"format": "hil-vision-calibration/1", "kind": "scale", "mm_per_px": 0.3, "origin_px": [0, 0]})))),
    Case("mm-per-px for a spatial rig", TRACK + ["--mm-per-px", "0.3", "--origin-px", "0", "0"],
         "hil: error: --mm-per-px/--origin-px are for planar rigs; a spatial rig needs --calibration CAL.json (hil vision calibrate --views ...)",
         setup=_copy("small.avi")),
    Case("no calibration", TRACK,
         "hil: error: a spatial rig needs --calibration CAL.json (a camera calibration from hil vision calibrate --views)",
         setup=_copy("small.avi")),
    Case("missing video", ["vision", "track", "nothere.avi", "--rig", RIG, "--calibration", "cal.json", "--out", "p.csv"],
         "hil: error: nothere.avi: no such video file", setup=_copy("cal.json")),
    Case("missing calibration", TRACK + ["--calibration", "nothere.json"],
         "hil: error: nothere.json: cannot read: No such file or directory", setup=_copy("small.avi")),
    Case("rig with 3 markers", ["vision", "track", "small.avi", "--rig", "rig.toml", "--calibration", "cal.json", "--out", "p.csv"],
         "hil: error: rig.toml: markers: body 'platform' has 3 markers; a tracked body needs at least 4",
         setup=_rig(lambda t: t[: t.index('[[markers]]\nname = "p4"')] + t[t.index("# Centred on the neutral"):])),
    Case("rig duplicate marker name", ["vision", "track", "small.avi", "--rig", "rig.toml", "--calibration", "cal.json", "--out", "p.csv"],
         "hil: error: rig.toml: markers: name 'p1' used by more than one marker",
         setup=_rig(lambda t: t.replace('name = "p2"', 'name = "p1"'))),
    Case("rig marker NaN", ["vision", "track", "small.avi", "--rig", "rig.toml", "--calibration", "cal.json", "--out", "p.csv"],
         "hil: error: rig.toml: markers[1].position_body_mm: all values must be finite",
         setup=_rig(lambda t: t.replace("position_body_mm = [30.0, 70.0, 12.0]", "position_body_mm = [30.0, 70.0, nan]"))),
    Case("rig markers overlap", ["vision", "track", "small.avi", "--rig", "rig.toml", "--calibration", "cal.json", "--out", "p.csv"],
         "hil: error: rig.toml: markers: markers 'p1' and 'p2' on 'platform' overlap (2.0 mm apart)",
         setup=_rig(lambda t: t.replace("position_body_mm = [30.0, 70.0, 12.0]", "position_body_mm = [82.0, 0.0, 12.0]"))),
    Case("rig marker on an unknown body", ["vision", "track", "small.avi", "--rig", "rig.toml", "--calibration", "cal.json", "--out", "p.csv"],
         "hil: error: rig.toml: markers[0].body: 'plate' is not one of 'leg1', 'leg2', 'leg3', 'leg4', 'leg5', 'leg6', 'platform'",
         setup=_rig(lambda t: t.replace('name = "p1"\nbody = "platform"', 'name = "p1"\nbody = "plate"'))),
    Case("calibrate wrong board dimensions", ["vision", "calibrate", "--views", "views", "--extrinsics", "plate.png", "--board", "18x12",
                                              "--square-mm", "20", "--out", "c.json"],
         "hil: error: a 18x12 checkerboard was found in 0 of 4 views; intrinsics need at least 3 (is --board COLSxROWS the inner-corner count?)",
         setup=_copy("views", "plate.png")),
    Case("calibrate without extrinsics", ["vision", "calibrate", "--views", "views"] + BOARD + ["--out", "c.json"],
         "hil: error: --views needs --extrinsics IMAGE: a view of the board lying on the base plate at --board-origin-mm (or of the base markers with --base-markers), which places the camera in the base frame",
         setup=_copy("views")),
    Case("calibrate missing view", ["vision", "calibrate", "--views", "views", "nothere.png", "--extrinsics", "plate.png"] + BOARD + ["--out", "c.json"],
         "hil: error: nothere.png: no such image file", setup=_copy("views", "plate.png")),
    Case("calibrate corrupt view", ["vision", "calibrate", "--views", "views", "bad.png", "--extrinsics", "plate.png"] + BOARD + ["--out", "c.json"],
         "hil: error: bad.png: cannot read an image (not a PNG/JPEG, or damaged)",
         setup=lambda tmp: (_copy("views", "plate.png")(tmp), (tmp / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n broken"))),
    Case("calibrate views of two sizes", ["vision", "calibrate", "--views", "views", "small_view.png", "--extrinsics", "plate.png"] + BOARD
         + ["--out", "c.json"], "hil: error: small_view.png: 320x240 px, but the first view is 640x480 px: one camera, one size",
         setup=_copy("views", "plate.png", "small_view.png")),
    Case("calibrate square NaN", ["vision", "calibrate", "--views", "views", "--extrinsics", "plate.png", "--board", "17x12",
                                  "--square-mm", "nan", "--out", "c.json"],
         "hil vision calibrate: error: argument --square-mm: must be a finite number of mm in (0, 10000], got 'nan'",
         setup=_copy("views", "plate.png")),
    Case("calibrate empty folder", ["vision", "calibrate", "--views", "empty", "--extrinsics", "plate.png"] + BOARD + ["--out", "c.json"],
         "hil: error: empty: no images (.png, .jpg, .jpeg, .bmp, .tif, .tiff) in this folder",
         setup=lambda tmp: (_copy("plate.png")(tmp), (tmp / "empty").mkdir())),
    Case("extrinsics with a planar calibration", ["vision", "calibrate", "--mm-per-px", "0.3", "--origin-px", "0", "0",
                                                  "--extrinsics", "plate.png", "--out", "c.json"],
         "hil: error: --extrinsics goes with --views (a full camera calibration)", setup=_copy("plate.png")),
    Case("render spatial to mcap", ["vision", "render", "out.mcap", "--rig", RIG, "--duration", "0.1", "--no-progress"],
         "hil: error: out.mcap: a spatial rig renders to .avi (MJPG) or .mp4 (mp4v)"),
    Case("render spatial with --occlude", ["vision", "render", "out.avi", "--rig", RIG, "--duration", "0.1", "--occlude", "1:0:1",
                                           "--no-progress"],
         "hil: error: --occlude is for planar rigs (the spatial camera has links as occluders; --calibration-views for calibration)"),
    Case("render into a non-empty views folder", ["vision", "render", "out.avi", "--rig", RIG, "--duration", "0.1",
                                                  "--calibration-views", "views", "--no-progress"],
         "hil: error: --calibration-views views: must be a new or empty folder (nothing is overwritten)", setup=_copy("views")),
    # ChArUco boards, k3 held, base markers, an existing output
    Case("charuco not COLSxROWS", CALIB + ["--charuco", "abc", "--out", "c.json"],
         "hil: error: --charuco must be COLSxROWS such as 9x6, got 'abc'", setup=_copy("views", "plate.png")),
    Case("charuco too small", CALIB + ["--charuco", "2x2", "--out", "c.json"],
         "hil: error: --charuco 2x2: a ChArUco board needs at least 3x3 squares", setup=_copy("views", "plate.png")),
    Case("charuco marker larger than its square", CALIB + ["--charuco", "18x13", "--marker-mm", "25", "--out", "c.json"],
         "hil: error: --marker-mm 25: the marker must be smaller than the 20 mm square", setup=_copy("views", "plate.png")),
    Case("charuco marker NaN", CALIB + ["--charuco", "18x13", "--marker-mm", "nan", "--out", "c.json"],
         "hil vision calibrate: error: argument --marker-mm: must be a finite number of mm in (0, 10000], got 'nan'",
         setup=_copy("views", "plate.png")),
    Case("charuco unknown dictionary", CALIB + ["--charuco", "18x13", "--aruco-dict", "DICT_5X5_2500", "--out", "c.json"],
         "hil: error: --aruco-dict 'DICT_5X5_2500': not an OpenCV ArUco dictionary (such as DICT_5X5_250)",
         setup=_copy("views", "plate.png")),
    Case("charuco board too large for its dictionary", CALIB + ["--charuco", "30x20", "--aruco-dict", "DICT_4X4_50", "--out", "c.json"],
         "hil: error: --charuco 30x20: needs 300 markers, --aruco-dict DICT_4X4_50 has 50", setup=_copy("views", "plate.png")),
    Case("charuco on checkerboard views", CALIB + ["--charuco", "18x13", "--out", "c.json"],
         "hil: error: a 18x13 ChArUco board (20 mm squares, 15 mm DICT_5X5_250 markers) was found in 0 of 4 views; intrinsics "
         "need at least 3 (are --charuco, --marker-mm and --aruco-dict the printed board's?)", setup=_copy("views", "plate.png")),
    Case("marker-mm without charuco", CALIB + ["--marker-mm", "15", "--out", "c.json"],
         "hil: error: --marker-mm goes with --charuco", setup=_copy("views", "plate.png")),
    Case("k3 with a planar calibration", ["vision", "calibrate", "--mm-per-px", "0.3", "--origin-px", "0", "0", "--k3", "zero",
                                              "--out", "c.json"],
         "hil: error: --k3 goes with --views (a full camera calibration)"),
    Case("k3 mode typo", CALIB + ["--k3", "fixed", "--out", "c.json"],
         "hil vision calibrate: error: argument --k3: invalid choice: 'fixed' (choose from 'auto', 'free', 'zero')",
         setup=_copy("views", "plate.png")),
    Case("calibration exists", CALIB + ["--out", "c.json"],
         "hil: error: c.json: the file exists; give --force to replace it",
         setup=lambda tmp: (_copy("views", "plate.png")(tmp), (tmp / "c.json").write_text("{}"))),
    Case("base markers without a rig", CALIB + ["--base-markers", "m.csv", "--out", "c.json"],
         "hil: error: --base-markers needs --rig R: the rig's [camera] is where the markers are looked for",
         setup=_markers("b1,150,20,0\nb2,90,110,10\nb3,-30,120,0\nb4,-140,70,20\n")),
    Case("rig without base markers", CALIB + ["--rig", RIG, "--out", "c.json"],
         "hil: error: --rig goes with --base-markers (its [camera] labels the markers)", setup=_copy("views", "plate.png")),
    Case("base markers missing", CALIB + ["--base-markers", "nothere.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: nothere.csv: cannot read: No such file or directory", setup=_copy("views", "plate.png")),
    Case("base markers NaN", CALIB + ["--base-markers", "m.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: m.csv: line 3: x_mm, y_mm, z_mm must be finite",
         setup=_markers("b1,150,20,0\nb2,nan,110,10\nb3,-30,120,0\nb4,-140,70,20\n")),
    Case("base markers not numbers", CALIB + ["--base-markers", "m.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: m.csv: line 2: x_mm, y_mm, z_mm must be numbers",
         setup=_markers("b1,150mm,20,0\nb2,90,110,10\nb3,-30,120,0\nb4,-140,70,20\n")),
    Case("base markers wrong columns", CALIB + ["--base-markers", "m.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: m.csv: expected columns name,x_mm,y_mm,z_mm, got ['name', 'x', 'y', 'z']",
         setup=_markers("b1,150,20,0\n", header="name,x,y,z")),
    Case("base markers too few", CALIB + ["--base-markers", "m.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: m.csv: 3 base markers; the camera's pose needs at least 4",
         setup=_markers("b1,150,20,0\nb2,90,110,10\nb3,-30,120,0\n")),
    Case("base markers named twice", CALIB + ["--base-markers", "m.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: m.csv: line 3: marker name 'b1' used twice",
         setup=_markers("b1,150,20,0\nb1,90,110,10\nb3,-30,120,0\nb4,-140,70,20\n")),
    Case("base markers not in the image", CALIB + ["--base-markers", "m.csv", "--rig", RIG, "--out", "c.json"],
         "hil: error: plate.png: 0 of 4 base markers found within 40 px of where the rig's camera puts them (0 red blobs in "
         "the image); at least 4 needed",
         setup=_markers("b1,150,20,0\nb2,90,110,10\nb3,-30,120,0\nb4,-140,70,20\n")),
    Case("calib3d plot exists", ["perf", "calib3d", "--plot", "p.png", "--no-progress"],
         "hil: error: p.png: the file exists; choose another name", setup=lambda tmp: (tmp / "p.png").write_bytes(b"x")),
    Case("calib3d plot in a missing folder", ["perf", "calib3d", "--plot", "nowhere/p.png", "--no-progress"],
         "hil: error: nowhere/p.png: the folder nowhere does not exist"),
    Case("render charuco without views", ["vision", "render", "out.avi", "--rig", RIG, "--duration", "0.1", "--charuco", "18x13",
                                          "--no-progress"],
         "hil: error: --charuco goes with --calibration-views DIR"),
    Case("render planar with --charuco", ["vision", "render", "out.avi", "--rig", "planar_3rpr_paper", "--duration", "0.1",
                                          "--charuco", "18x13", "--no-progress"],
         "hil: error: --charuco is for spatial rigs; planar rigs use --checkerboard"),
    Case("render planar with --calibration-views", ["vision", "render", "out.avi", "--rig", "planar_3rpr_paper", "--duration", "0.1",
                                                    "--calibration-views", "cv", "--no-progress"],
         "hil: error: --calibration-views is for spatial rigs; planar rigs use --checkerboard"),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
