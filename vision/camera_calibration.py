"""Full camera calibration: intrinsics from several checkerboard views (``cv2.calibrateCamera``,
k1 k2 p1 p2 k3), extrinsics from a board lying at a known place on the base plate, and the
calibration JSON the 3-D pipeline reads.

File (``"format": "hil-vision-camera/1"``): ``camera_matrix`` (3×3), ``dist_coeffs`` (OpenCV
order k1, k2, p1, p2, k3), ``rvec``/``tvec`` mapping base-frame points in mm to camera-frame
points, X_cam = R(rvec)·X_base + tvec, ``image_size`` [w, h] px, ``rms_reprojection_px`` and
``n_views`` of the intrinsic fit, ``extrinsic_rms_px`` of the board used for the extrinsics,
``std_intrinsics`` (optional) each intrinsic's standard deviation from the fit, by name (fx fy
cx cy k1 k2 p1 p2 k3; null where unknown). Boards: checkerboard here, ChArUco in vision.charuco;
other extrinsics (ChArUco, base markers) in vision.extrinsics.
:func:`load_any` also reads the planar calibration files (vision.calibration).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vision.board import board_corners_mm
from vision.calibration import FORMAT as PLANAR_FORMAT
from vision.calibration import Calibration, checkerboard_points
from vision.camera import CameraModel
from vision.charuco import CharucoSpec, detect_charuco
from vision.errors import CalibrationError
from vision.lazy import lazy_module
from vision.textfile import read_text

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

FORMAT = "hil-vision-camera/1"
STD_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
# k3: "free" fits it; "zero" holds it at 0; "auto" fits it and holds it at 0 when the fit
# cannot tell it from 0 (|k3| below K3_SIGNIFICANT_SD of its own standard deviations)
K3_MODES = ("auto", "free", "zero")
K3_SIGNIFICANT_SD = 2.0
MIN_VIEWS = 3  # Zhang's method: two views fix f only with square pixels; three in general


@dataclass(frozen=True, eq=False)
class CameraCalibration:
    camera_matrix: np.ndarray  # (3, 3)
    dist_coeffs: np.ndarray  # (5,) k1, k2, p1, p2, k3
    rvec: np.ndarray  # (3,) base → camera rotation (Rodrigues)
    tvec: np.ndarray  # (3,) mm
    image_size: tuple[int, int]  # (width, height) px
    rms_reprojection_px: float = math.nan
    n_views: int = 0
    extrinsic_rms_px: float = math.nan
    source: str = ""
    # standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3 from the fit's Jacobian
    # (cv2.calibrateCameraExtended's stdDeviationsIntrinsics); NaN when unknown
    std_intrinsics: np.ndarray = field(default_factory=lambda: np.full(9, np.nan))

    @property
    def R_cam_base(self) -> np.ndarray:
        return cv2.Rodrigues(np.asarray(self.rvec, dtype=float).reshape(3, 1))[0]

    def camera_model(self) -> CameraModel:
        w, h = self.image_size
        return CameraModel(w, h, self.camera_matrix, self.dist_coeffs, self.R_cam_base, self.tvec)

    @classmethod
    def from_camera_model(cls, cam: CameraModel, source: str = "camera model") -> "CameraCalibration":
        rvec = cv2.Rodrigues(cam.R_cam_base)[0].ravel()
        return cls(cam.camera_matrix, cam.dist_coeffs, rvec, cam.t_cam_base_mm, cam.image_size,
                   0.0, 0, 0.0, source)

    def with_extrinsics(self, rvec, tvec, rms_px: float, source: str) -> "CameraCalibration":
        return replace(self, rvec=np.asarray(rvec, float).ravel(), tvec=np.asarray(tvec, float).ravel(),
                       extrinsic_rms_px=float(rms_px), source=source)

    def planar(self) -> Calibration:
        """The pixel → plane z = 0 calibration this camera implies (for the planar rigs)."""
        cam = self.camera_model()
        H = np.linalg.inv(cam.plane_to_undistorted)
        return Calibration("homography", H_mm_from_px=H / H[2, 2], camera_matrix=cam.camera_matrix,
                           dist_coeffs=cam.dist_coeffs, image_size=cam.image_size,
                           residual_rms_mm=math.nan, residual_max_mm=math.nan, n_points=0, source=self.source)

    def check_image_size(self, size, what) -> None:
        if tuple(int(v) for v in size) != tuple(self.image_size):
            raise CalibrationError(
                f"{what}: frames are {size[0]}x{size[1]} px but the calibration {self.source} is for "
                f"{self.image_size[0]}x{self.image_size[1]} px (another camera or resolution)"
            )

    # --- files ---------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "source": self.source,
            "camera_matrix": np.asarray(self.camera_matrix).tolist(),
            "dist_coeffs": np.asarray(self.dist_coeffs).tolist(),
            "rvec": np.asarray(self.rvec).tolist(),
            "tvec": np.asarray(self.tvec).tolist(),
            "image_size": list(self.image_size),
            "rms_reprojection_px": self.rms_reprojection_px,
            "n_views": self.n_views,
            "extrinsic_rms_px": self.extrinsic_rms_px,
            "std_intrinsics": {name: (None if not math.isfinite(v) else float(v))
                               for name, v in zip(STD_NAMES, np.asarray(self.std_intrinsics, dtype=float))},
        }

    def save(self, path) -> None:
        doc = self.to_dict()
        for key in ("camera_matrix", "dist_coeffs", "rvec", "tvec"):
            if not np.all(np.isfinite(np.asarray(doc[key], dtype=float))):
                raise CalibrationError(f"{self.source}: calibration key {key!r} is not finite; nothing written")
        for key in ("rms_reprojection_px", "extrinsic_rms_px"):
            if not math.isfinite(doc[key]):
                doc[key] = None
        Path(path).write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")

    @classmethod
    def from_dict(cls, doc: dict, path) -> "CameraCalibration":
        def array(key, shapes, what):
            if key not in doc:
                raise CalibrationError(f"{path}: missing key {key!r}")
            try:
                a = np.asarray(doc[key], dtype=float)
            except (TypeError, ValueError):
                raise CalibrationError(f"{path}: key {key!r} must be {what} of numbers") from None
            if a.shape not in shapes:
                raise CalibrationError(f"{path}: key {key!r} must be {what}, got shape {list(a.shape)}")
            if not np.all(np.isfinite(a)):
                raise CalibrationError(f"{path}: key {key!r} has a non-finite number")
            return a

        K = array("camera_matrix", [(3, 3)], "a 3x3 matrix")
        if not (K[0, 0] > 0 and K[1, 1] > 0 and K[2, 2] == 1 and not K[1, 0] and not K[2, 0] and not K[2, 1]):
            raise CalibrationError(f"{path}: key 'camera_matrix' must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        dist = array("dist_coeffs", [(5,), (1, 5)], "5 numbers k1, k2, p1, p2, k3").ravel()
        rvec = array("rvec", [(3,), (3, 1), (1, 3)], "3 numbers").ravel()
        tvec = array("tvec", [(3,), (3, 1), (1, 3)], "3 numbers (mm)").ravel()
        size = array("image_size", [(2,)], "[width, height] in px")
        if np.any(size < 1) or np.any(size != np.round(size)) or np.any(size > 1e5):
            raise CalibrationError(f"{path}: key 'image_size' must be whole pixels [width, height], got {doc['image_size']}")
        try:
            rms = doc.get("rms_reprojection_px")
            ext = doc.get("extrinsic_rms_px")
            n_views = int(doc.get("n_views", 0))
            rms = math.nan if rms is None else float(rms)
            ext = math.nan if ext is None else float(ext)
        except (TypeError, ValueError):
            raise CalibrationError(f"{path}: keys 'rms_reprojection_px', 'extrinsic_rms_px' and 'n_views' must be numbers") from None
        std = doc.get("std_intrinsics")
        if std is None:
            std = {}
        if not isinstance(std, dict) or any(k not in STD_NAMES for k in std) or any(
                v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0)
                for v in std.values()):
            raise CalibrationError(f"{path}: key 'std_intrinsics' must map {', '.join(STD_NAMES)} to standard deviations "
                                   "(non-negative numbers or null)")
        sd = np.array([math.nan if std.get(k) is None else float(std[k]) for k in STD_NAMES])
        return cls(K, dist, rvec, tvec, (int(size[0]), int(size[1])), rms, n_views, ext, str(path), sd)

    @classmethod
    def load(cls, path) -> "CameraCalibration":
        doc = _read_json(path)
        if doc.get("format") != FORMAT:
            raise CalibrationError(f"{path}: key 'format' must be {FORMAT!r}")
        return cls.from_dict(doc, path)


def _read_json(path) -> dict:
    try:
        doc = json.loads(read_text(path, CalibrationError))
    except RecursionError:
        raise CalibrationError(f"{path}: not a JSON calibration file (nested too deeply)") from None
    except json.JSONDecodeError as exc:
        raise CalibrationError(f"{path}: not a JSON calibration file ({exc})") from None
    if not isinstance(doc, dict):
        raise CalibrationError(f"{path}: not a JSON calibration file (expected an object)")
    return doc


def load_any(path):
    """A camera calibration (3-D) or a planar calibration file, by its ``format`` key."""
    doc = _read_json(path)
    fmt = doc.get("format")
    if fmt == FORMAT:
        return CameraCalibration.from_dict(doc, path)
    if fmt == PLANAR_FORMAT:
        return Calibration.load(path)
    raise CalibrationError(f"{path}: key 'format' must be {FORMAT!r} or {PLANAR_FORMAT!r}, got {fmt!r}")


# --- fitting -------------------------------------------------------------------------------


def board_object_points(square_mm: float, inner_corners) -> np.ndarray:
    """Inner corners (N, 3) in the board's own frame (z = 0), OpenCV's row-major order."""
    xy = board_corners_mm((0.0, 0.0), square_mm, inner_corners)
    return np.column_stack([xy, np.zeros(len(xy))])


def _check_board(square_mm, inner_corners):
    cols, rows = inner_corners
    if not (math.isfinite(square_mm) and square_mm > 0):
        raise CalibrationError(f"--square-mm {square_mm:g}: the square size must be a positive number of mm")
    if cols < 2 or rows < 2:
        raise CalibrationError(f"--board {cols}x{rows}: needs at least 2x2 inner corners")


def calibrate_intrinsics(views, inner_corners, square_mm: float, *, names=None, k3: str = "auto") -> CameraCalibration:
    """Intrinsics from checkerboard views (BGR or grey images of one camera): K and (k1, k2, p1,
    p2, k3) by ``cv2.calibrateCameraExtended``. Views where the board is not found are skipped; fewer
    than three usable views, or views of another size, are refused. The extrinsics are left at
    identity (set them with :func:`extrinsics_from_board`). ``k3``: see :data:`K3_MODES`."""
    _check_board(square_mm, inner_corners)
    cols, rows = inner_corners
    obj = board_object_points(square_mm, inner_corners).astype(np.float32)

    def detect(img):
        px = checkerboard_points(img, inner_corners)
        return None if px is None else (obj, px)

    return _calibrate(views, names, detect, f"a {cols}x{rows} checkerboard",
                      "is --board COLSxROWS the inner-corner count?", "checkerboard views", k3)


def calibrate_intrinsics_charuco(views, spec: CharucoSpec, *, names=None, k3: str = "auto") -> CameraCalibration:
    """Intrinsics from ChArUco views: each view contributes the corners it identifies (at least
    charuco.MIN_CORNERS), so the board may run off the image, into its corners."""
    board = spec.board()
    obj = spec.corners_board_mm().astype(np.float32)

    def detect(img):
        found = detect_charuco(img, spec, board)
        return None if found is None else (obj[found[0]], found[1])

    return _calibrate(views, names, detect, f"a {spec.describe()}",
                      "are --charuco, --marker-mm and --aruco-dict the printed board's?", "ChArUco views", k3)


def _calibrate(views, names, detect, what, hint, kind, k3) -> CameraCalibration:
    if k3 not in K3_MODES:
        raise CalibrationError(f"--k3 {k3!r}: must be one of {', '.join(K3_MODES)}")
    names = list(names) if names is not None else [f"view {i}" for i in range(len(views))]
    obj_pts, img_pts, size, used = [], [], None, []
    for name, img in zip(names, views):
        s = (img.shape[1], img.shape[0])
        if size is None:
            size = s
        elif s != size:
            raise CalibrationError(f"{name}: {s[0]}x{s[1]} px, but the first view is {size[0]}x{size[1]} px: one camera, one size")
        found = detect(img)
        if found is not None:
            obj_pts.append(np.asarray(found[0], np.float32))
            img_pts.append(np.asarray(found[1], np.float32).reshape(-1, 1, 2))
            used.append(name)
    if len(used) < MIN_VIEWS:
        raise CalibrationError(f"{what} was found in {len(used)} of {len(names)} views; intrinsics need at least "
                               f"{MIN_VIEWS} ({hint})")
    held = k3 == "zero"
    rms, K, dist, std = _fit(obj_pts, img_pts, size, held)
    if k3 == "auto" and not abs(dist[4]) >= K3_SIGNIFICANT_SD * std[8]:
        # k3 indistinguishable from 0 (a narrow field, where k2 r^4 and k3 r^6 have nearly the
        # same shape): free, it only trades off against k2 (BENCHMARKS.md, issue 14)
        held = True
        rms, K, dist, std = _fit(obj_pts, img_pts, size, True)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(dist))):
        raise CalibrationError(f"calibrateCamera did not converge over {len(used)} views (degenerate views?)")
    return CameraCalibration(K, dist, np.zeros(3), np.zeros(3), size, float(rms), len(used), math.nan,
                             f"{len(used)} {kind}" + (" (k3 held at 0)" if held else ""), std)


def _fit(obj_pts, img_pts, size, hold_k3: bool):
    flags = cv2.CALIB_FIX_K3 if hold_k3 else 0
    rms, K, dist, _, _, std, _, _ = cv2.calibrateCameraExtended(obj_pts, img_pts, size, None, None, flags=flags)
    dist = np.asarray(dist, dtype=float).ravel()[:5]
    std = np.asarray(std, dtype=float).ravel()[:9]
    if hold_k3:
        std[8] = 0.0
    return rms, K, dist, std


def extrinsics_from_board(calibration: CameraCalibration, image, inner_corners, square_mm: float, origin_mm,
                          *, source: str = "board") -> CameraCalibration:
    """The camera's pose in the base frame from one view of a board lying on the base plate
    (z = 0) with its outer corner next to the first inner corner at ``origin_mm`` and its rows
    along base +x (the black origin square fixes the orientation, as for the planar
    calibration). The detector's corner order may start at any corner: the ordering kept puts
    the camera above the plate (z > 0) and a black square at the board origin."""
    _check_board(square_mm, inner_corners)
    if not all(math.isfinite(float(v)) for v in origin_mm):
        raise CalibrationError(f"--board-origin-mm {' '.join(f'{float(v):g}' for v in origin_mm)}: must be finite mm")
    calibration.check_image_size((image.shape[1], image.shape[0]), source)
    cols, rows = inner_corners
    px = checkerboard_points(image, inner_corners)
    if px is None:
        raise CalibrationError(f"{source}: no {cols}x{rows} checkerboard found")
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    xy = board_corners_mm(origin_mm, square_mm, inner_corners)
    base = np.column_stack([xy, np.zeros(len(xy))])
    grid = px.reshape(rows, cols, 2)
    orders = [grid, grid[::-1, ::-1], grid[::-1, :], grid[:, ::-1]]
    if rows == cols:
        orders += [o.transpose(1, 0, 2) for o in orders]
    K, dist = calibration.camera_matrix, calibration.dist_coeffs
    first_square = np.array([[origin_mm[0] + square_mm / 2, origin_mm[1] + square_mm / 2, 0.0]])
    best = None
    for order in orders:
        pts = order.reshape(-1, 2)
        ok, rvec, tvec = cv2.solvePnP(base, pts, K, dist, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            continue
        rvec, tvec = cv2.solvePnPRefineLM(base, pts, K, dist, rvec, tvec)
        R = cv2.Rodrigues(rvec)[0]
        centre = -R.T @ tvec.ravel()
        if centre[2] <= 0:
            continue
        proj = cv2.projectPoints(base, rvec, tvec, K, dist)[0].reshape(-1, 2)
        rms = float(np.sqrt(np.mean(np.sum((proj - pts) ** 2, axis=1))))
        u, v = cv2.projectPoints(first_square, rvec, tvec, K, dist)[0].reshape(2)
        iu, iv = int(round(u)), int(round(v))
        if not (0 <= iu < gray.shape[1] and 0 <= iv < gray.shape[0]):
            continue
        if float(gray[iv, iu]) < 0.5 * (float(gray.max()) + float(gray.min())) and (best is None or rms < best[2]):
            best = (rvec, tvec, rms)
    if best is None:
        raise CalibrationError(
            f"{source}: cannot orient the {cols}x{rows} board: its origin square must be black and the camera above it"
        )
    return calibration.with_extrinsics(best[0], best[1], best[2], f"{calibration.source}; extrinsics from {source}")
