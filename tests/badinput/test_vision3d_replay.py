"""Bad inputs of `hil replay --video/--calibration` for a spatial (6-UPS) session: a video of
another session, a video missing, a calibration of another camera size, a calibration JSON
that is corrupt, has a NaN, lacks a key or has a wrong shape, and a planar calibration."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from tests.badinput.conftest import Case, check_case, parametrize
from tests.vision.spatial_sessions import assets
from vision.calibration import Calibration


def _copy(*names, edit_cal=None, raw_cal=None):
    def setup(tmp: Path):
        for name in names:
            shutil.copy(assets() / name, tmp / name)
            if name.endswith(".avi"):
                shutil.copy(assets() / f"{name}.timestamps.csv", tmp / f"{name}.timestamps.csv")
        if edit_cal is not None:
            doc = json.loads((assets() / "cal.json").read_text())
            edit_cal(doc)
            (tmp / "bad.json").write_text(json.dumps(doc))
        if raw_cal is not None:
            (tmp / "bad.json").write_text(raw_cal)
    return setup


def _planar(tmp: Path):
    _copy("s.mcap", "s.avi")(tmp)
    Calibration.scale(0.8, (320, 240)).save(tmp / "bad.json")


def _nan(doc):
    doc["dist_coeffs"][1] = float("nan")


def _shape(doc):
    doc["camera_matrix"] = doc["camera_matrix"][:2]


def _wide(doc):
    doc["image_size"] = [1280, 960]


REPLAY = ["replay", "{tmp}/s.mcap", "--video", "{tmp}/s.avi", "--out", "{tmp}/out"]
CAL = REPLAY + ["--calibration", "{tmp}/bad.json"]

CASES = [
    Case("video-of-another-session", ["replay", "{tmp}/s.mcap", "--video", "{tmp}/other.avi", "--calibration",
                                      "{tmp}/cal.json", "--out", "{tmp}/out"],
         r"re:hil: error: \S+/other\.avi: camera-IMU clock alignment correlation -?0\.\d{3} is below the threshold 0\.6 "
         r"\(a video of another session\?\); give --min-alignment-correlation -?[\d.]+ to accept it",
         setup=_copy("s.mcap", "other.avi", "cal.json")),
    Case("video-missing", ["replay", "{tmp}/s.mcap", "--video", "{tmp}/none.avi", "--calibration", "{tmp}/cal.json",
                           "--out", "{tmp}/out"],
         "hil: error: {tmp}/none.avi: no such video file", setup=_copy("s.mcap", "cal.json")),
    Case("calibration-of-another-camera-size", CAL,
         "hil: error: {tmp}/s.avi: frames are 640x480 px but the calibration {tmp}/bad.json is for 1280x960 px "
         "(another camera or resolution)", setup=_copy("s.mcap", "s.avi", edit_cal=_wide)),
    Case("nominal-camera-of-another-size", REPLAY,
         "hil: error: {tmp}/s.avi: frames are 640x480 px but the calibration rig 6ups-desk nominal camera is for "
         "1280x960 px (another camera or resolution)", setup=_copy("s.mcap", "s.avi")),
    Case("calibration-corrupt-json", CAL,
         "hil: error: {tmp}/bad.json: not a JSON calibration file (Expecting ',' delimiter: line 1 column 34 (char 33))",
         setup=_copy("s.mcap", "s.avi", raw_cal='{"format": "hil-vision-camera/1" "camera_matrix": ')),
    Case("calibration-nan", CAL, "hil: error: {tmp}/bad.json: key 'dist_coeffs' has a non-finite number",
         setup=_copy("s.mcap", "s.avi", edit_cal=_nan)),
    Case("calibration-missing-key", CAL, "hil: error: {tmp}/bad.json: missing key 'tvec'",
         setup=_copy("s.mcap", "s.avi", edit_cal=lambda d: d.pop("tvec"))),
    Case("calibration-wrong-shape", CAL,
         "hil: error: {tmp}/bad.json: key 'camera_matrix' must be a 3x3 matrix, got shape [2, 3]",
         setup=_copy("s.mcap", "s.avi", edit_cal=_shape)),
    Case("calibration-planar-for-a-spatial-rig", CAL,
         "hil: error: {tmp}/bad.json: a spatial rig needs a camera calibration (hil vision calibrate --views), not a planar one",
         setup=_planar),
]


@parametrize(CASES)
def test_bad_input(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
