"""Pixels → base-frame millimetres on the mechanism plane.

Two kinds, one file format (JSON, ``"kind"`` selects):

* ``scale``: x = (u − U0)·S, y = (V0 − v)·S. The image u axis is base +x and image up
  is base +y; no lens model. Good for a camera square to the plane.
* ``homography``: undistort with the lens model (K, k1 k2 p1 p2 k3), then a plane
  homography. Fitted from point correspondences (checkerboard corners, base-joint
  markers, surveyed points). Without a known lens, radial distortion (k1, k2) about
  the image centre is estimated together with the homography from the same points
  (one view of a planar target fixes the pixel → plane map, which is all we need).

Residuals are reported in millimetres on the plane.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vision.camera import apply_homography, undistort_points
from vision.errors import CalibrationError
from vision.lazy import lazy_module
from vision.textfile import read_text

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

FORMAT = "hil-vision-calibration/1"


@dataclass(frozen=True)
class Calibration:
    kind: str  # "scale" or "homography"
    mm_per_px: float = math.nan
    origin_px: tuple[float, float] = (math.nan, math.nan)
    H_mm_from_px: np.ndarray | None = None  # undistorted pixels → plane mm
    camera_matrix: np.ndarray | None = None
    dist_coeffs: np.ndarray | None = None
    image_size: tuple[int, int] | None = None
    residual_rms_mm: float = math.nan
    residual_max_mm: float = math.nan
    n_points: int = 0
    source: str = ""
    _H_px_from_mm: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.kind == "homography":
            object.__setattr__(self, "_H_px_from_mm", np.linalg.inv(self.H_mm_from_px))

    # --- construction ----------------------------------------------------------------

    @classmethod
    def scale(cls, mm_per_px: float, origin_px) -> "Calibration":
        if not (mm_per_px > 0 and math.isfinite(mm_per_px)):
            raise CalibrationError(f"--mm-per-px must be a positive number, got {mm_per_px}")
        u0, v0 = map(float, origin_px)
        if not (math.isfinite(u0) and math.isfinite(v0)):
            raise CalibrationError(f"--origin-px {u0:g} {v0:g}: the origin pixel must be finite")
        return cls("scale", mm_per_px=float(mm_per_px), origin_px=(u0, v0), source="scale")

    @classmethod
    def from_points(
        cls,
        image_px,
        plane_mm,
        *,
        camera_matrix=None,
        dist_coeffs=None,
        image_size=None,
        estimate_distortion: bool | None = None,
        source: str = "points",
    ) -> "Calibration":
        """Fit from correspondences: observed pixels (N, 2) ↔ plane points (N, 2) mm.

        With ``camera_matrix``/``dist_coeffs`` the pixels are undistorted first; otherwise,
        if ``estimate_distortion`` (default: when N ≥ 12), k1 and k2 are fitted jointly.
        """
        px = np.asarray(image_px, dtype=float).reshape(-1, 2)
        mm = np.asarray(plane_mm, dtype=float).reshape(-1, 2)
        if px.shape != mm.shape:
            raise CalibrationError(f"{source}: {len(px)} image points but {len(mm)} plane points")
        if len(px) < 3:
            raise CalibrationError(f"{source}: a calibration needs at least 3 points (4 for a homography), got {len(px)}")
        if not (np.all(np.isfinite(px)) and np.all(np.isfinite(mm))):
            raise CalibrationError(f"{source}: non-finite point coordinates")
        if image_size is None:
            image_size = (int(math.ceil(px[:, 0].max())) + 1, int(math.ceil(px[:, 1].max())) + 1)
        if len(px) == 3:
            # Three points (e.g. the base-joint markers) fix an affine map exactly: no
            # perspective, no lens model, and no redundancy to report a residual from.
            A = cv2.getAffineTransform(px.astype(np.float32), mm.astype(np.float32)).astype(float)
            H = np.vstack([A, [0.0, 0.0, 1.0]])
            if not np.all(np.isfinite(H)) or abs(np.linalg.det(A[:, :2])) < 1e-12:
                raise CalibrationError(f"{source}: the 3 points are collinear; no calibration")
            w = int(math.ceil(px[:, 0].max())) + 1 if image_size is None else image_size[0]
            h = int(math.ceil(px[:, 1].max())) + 1 if image_size is None else image_size[1]
            cal = cls("homography", H_mm_from_px=H, camera_matrix=np.eye(3), dist_coeffs=np.zeros(5),
                      image_size=(int(w), int(h)), n_points=3, source=f"{source} (affine from 3 points)")
            return cal._with_residuals(np.hypot(*(cal.px_to_mm(px) - mm).T))
        if camera_matrix is not None:
            K = np.asarray(camera_matrix, dtype=float)
            dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=float).ravel()
            und = undistort_points(px, K, dist)
            H = _fit_homography(und, mm, source)
        else:
            w, h = image_size
            f = float(max(w, h))  # nominal focal length: distortion is in units of it
            K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
            dist = np.zeros(5)
            H = _fit_homography(px, mm, source)
            if estimate_distortion is None:
                estimate_distortion = len(px) >= 12
            if estimate_distortion:
                H, dist = _fit_homography_radial(px, mm, K, H)
        cal = cls(
            "homography",
            H_mm_from_px=H,
            camera_matrix=K,
            dist_coeffs=dist,
            image_size=tuple(int(v) for v in image_size),
            n_points=len(px),
            source=source,
        )
        err = np.hypot(*(cal.px_to_mm(px) - mm).T)
        return cal._with_residuals(err)

    def _with_residuals(self, err_mm) -> "Calibration":
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if not k.startswith("_")}
        d["residual_rms_mm"] = float(np.sqrt(np.mean(err_mm**2)))
        d["residual_max_mm"] = float(np.max(err_mm))
        return Calibration(**d)

    # --- mapping ---------------------------------------------------------------------

    def px_to_mm(self, px) -> np.ndarray:
        p = np.asarray(px, dtype=float)
        if self.kind == "scale":
            u0, v0 = self.origin_px
            return np.stack([(p[..., 0] - u0) * self.mm_per_px, (v0 - p[..., 1]) * self.mm_per_px], axis=-1)
        if np.any(self.dist_coeffs):
            p = undistort_points(p, self.camera_matrix, self.dist_coeffs)
        return apply_homography(self.H_mm_from_px, p)

    def mm_to_px(self, mm) -> np.ndarray:
        q = np.asarray(mm, dtype=float)
        if self.kind == "scale":
            u0, v0 = self.origin_px
            return np.stack([q[..., 0] / self.mm_per_px + u0, v0 - q[..., 1] / self.mm_per_px], axis=-1)
        p = apply_homography(self._H_px_from_mm, q)
        if np.any(self.dist_coeffs):
            p = _distort(p, self.camera_matrix, self.dist_coeffs)
        return p

    def mm_per_px_at(self, px) -> float:
        """Local plane scale (mm per pixel) at a pixel, for sizing search windows."""
        if self.kind == "scale":
            return self.mm_per_px
        p = np.asarray(px, dtype=float).reshape(2)
        a = self.px_to_mm(np.array([p, p + (1.0, 0.0), p + (0.0, 1.0)]))
        du, dv = a[1] - a[0], a[2] - a[0]
        return float(math.sqrt(abs(du[0] * dv[1] - du[1] * dv[0])))

    # --- files -----------------------------------------------------------------------

    def to_dict(self) -> dict:
        d = {"format": FORMAT, "kind": self.kind, "source": self.source}
        if self.kind == "scale":
            d.update(mm_per_px=self.mm_per_px, origin_px=list(self.origin_px))
        else:
            d.update(
                H_mm_from_px=self.H_mm_from_px.tolist(),
                camera_matrix=self.camera_matrix.tolist(),
                dist_coeffs=self.dist_coeffs.tolist(),
                image_size=list(self.image_size),
                residual_rms_mm=self.residual_rms_mm,
                residual_max_mm=self.residual_max_mm,
                n_points=self.n_points,
            )
        return d

    def check_finite(self) -> None:
        """Refuse a calibration with a non-finite number anywhere: it would map every pixel to NaN."""
        for key, value in self.to_dict().items():
            if key in ("residual_rms_mm", "residual_max_mm") and self.n_points <= 3:
                continue  # no redundancy, no residual to report
            values = np.asarray(value, dtype=float).ravel() if isinstance(value, (list, float, int)) else None
            if values is not None and not np.all(np.isfinite(values)):
                raise CalibrationError(f"{self.source}: calibration key {key!r} is not finite ({value}); nothing written")

    def save(self, path) -> None:
        self.check_finite()
        Path(path).write_text(json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n")

    @classmethod
    def load(cls, path) -> "Calibration":
        path = Path(path)
        try:
            doc = json.loads(read_text(path, CalibrationError))
        except RecursionError:
            raise CalibrationError(f"{path}: not a JSON calibration file (nested too deeply)") from None
        except json.JSONDecodeError as exc:
            raise CalibrationError(f"{path}: not a JSON calibration file ({exc})") from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise CalibrationError(f"{path}: key 'format' must be {FORMAT!r}")
        kind = doc.get("kind")
        try:
            if kind == "scale":
                return cls("scale", mm_per_px=float(doc["mm_per_px"]), origin_px=tuple(map(float, doc["origin_px"])), source=str(path))
            if kind == "homography":
                H = np.asarray(doc["H_mm_from_px"], dtype=float).reshape(3, 3)
                K = np.asarray(doc["camera_matrix"], dtype=float).reshape(3, 3)
                dist = np.asarray(doc["dist_coeffs"], dtype=float).reshape(5)
                return cls(
                    "homography",
                    H_mm_from_px=H,
                    camera_matrix=K,
                    dist_coeffs=dist,
                    image_size=tuple(int(v) for v in doc["image_size"]),
                    residual_rms_mm=float(doc.get("residual_rms_mm", math.nan)),
                    residual_max_mm=float(doc.get("residual_max_mm", math.nan)),
                    n_points=int(doc.get("n_points", 0)),
                    source=str(path),
                )
        except KeyError as exc:
            raise CalibrationError(f"{path}: missing key {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"{path}: bad value ({exc})") from None
        raise CalibrationError(f"{path}: key 'kind' must be 'scale' or 'homography', got {kind!r}")


def _distort(px, K, dist):
    x = (px[..., 0] - K[0, 2]) / K[0, 0]
    y = (px[..., 1] - K[1, 2]) / K[1, 1]
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2**3
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd * K[0, 0] + K[0, 2], yd * K[1, 1] + K[1, 2]], axis=-1)


def _fit_homography(px, mm, source):
    # Least squares over all points (method 0): the correspondences are trusted, and the
    # DLT is refined by OpenCV's Levenberg-Marquardt on the reprojection error.
    H, _ = cv2.findHomography(px.astype(np.float64), mm.astype(np.float64), 0)
    if H is None or not np.all(np.isfinite(H)):
        raise CalibrationError(f"{source}: points are degenerate (collinear?); no homography")
    H = H / H[2, 2]
    # OpenCV's DLT stops at ~1e-6 relative accuracy; polish on the plane error in mm.
    from scipy.optimize import least_squares  # scipy takes ~1 s to import: only its callers pay, not `hil --help`

    sol = least_squares(
        lambda h: (apply_homography(np.append(h, 1.0).reshape(3, 3), px) - mm).ravel(),
        H.ravel()[:8],
        method="lm",
        x_scale="jac",
        xtol=1e-15,
        ftol=1e-15,
    )
    return np.append(sol.x, 1.0).reshape(3, 3)


def _fit_homography_radial(px, mm, K, H0):
    """Joint fit of H (mm ← undistorted px) and k1, k2, minimising plane error in mm."""

    def residual(params):
        H = np.append(params[:8], 1.0).reshape(3, 3)
        dist = np.array([params[8], params[9], 0.0, 0.0, 0.0])
        und = undistort_points(px, K, dist)
        return (apply_homography(H, und) - mm).ravel()

    x0 = np.concatenate([H0.ravel()[:8], [0.0, 0.0]])
    from scipy.optimize import least_squares  # scipy takes ~1 s to import: only its callers pay, not `hil --help`

    sol = least_squares(residual, x0, method="lm", x_scale="jac", xtol=1e-15, ftol=1e-15)
    H = np.append(sol.x[:8], 1.0).reshape(3, 3)
    return H, np.array([sol.x[8], sol.x[9], 0.0, 0.0, 0.0])


def checkerboard_points(bgr, inner_corners: tuple[int, int]):
    """Sub-pixel inner corners of a checkerboard, (N, 2) in OpenCV's row-major order."""
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY) if bgr.ndim == 3 else bgr
    ok, corners = cv2.findChessboardCornersSB(gray, tuple(inner_corners), flags=cv2.CALIB_CB_ACCURACY)
    if not ok:
        return None
    return corners.reshape(-1, 2).astype(float)


def board_corners_mm(origin_mm, square_mm: float, inner_corners: tuple[int, int]) -> np.ndarray:
    """Inner corners of a board on the plane, row-major along base +x then +y.

    ``origin_mm`` is the outer corner of the board next to the first inner corner;
    the square between them is black (this fixes the board's orientation)."""
    cols, rows = inner_corners
    ox, oy = origin_mm
    return np.array([[ox + square_mm * (1 + i), oy + square_mm * (1 + j)] for j in range(rows) for i in range(cols)])


def calibrate_checkerboard(
    bgr, inner_corners, square_mm: float, origin_mm, *, estimate_distortion: bool = True, source: str = "checkerboard"
) -> Calibration:
    """Calibration from one frame of a checkerboard lying on the plane.

    The detector's corner order can start at any board corner and run along either
    axis. Of the orderings, the right one maps image → plane with reversed
    orientation (image v points down, base y up, camera in front of the plane), has
    base +x along image +u (a camera roll within ±45°, as the rig's cameras) and puts
    a black square at the board origin; every ordering fits equally well otherwise,
    so these checks decide it. A board given as ROWSxCOLS is refused, not fitted 90° off.
    """
    cols, rows = inner_corners
    if not (math.isfinite(square_mm) and square_mm > 0):
        raise CalibrationError(f"--square-mm {square_mm:g}: the square size must be a positive number of mm")
    if not all(math.isfinite(float(v)) for v in origin_mm):
        raise CalibrationError(f"--board-origin-mm {' '.join(f'{float(v):g}' for v in origin_mm)}: must be finite mm")
    px = checkerboard_points(bgr, inner_corners)
    if px is None:
        raise CalibrationError(f"{source}: no {cols}x{rows} checkerboard found")
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY) if bgr.ndim == 3 else bgr
    mm = board_corners_mm(origin_mm, square_mm, inner_corners)
    grid = px.reshape(rows, cols, 2)
    # The detector finds a COLSxROWS pattern in a ROWSxCOLS board too (it is the same grid
    # turned 90°), and every ordering then fits equally well: the calibration would be 90°
    # off. The board lies with its COLS corners along base x, which the camera sees along
    # image u (roll within ±45°), so rows of COLS corners running along image v are swapped.
    along_row = np.mean(grid[:, -1] - grid[:, 0], axis=0)
    if rows != cols and abs(along_row[0]) < abs(along_row[1]):
        raise CalibrationError(
            f"--board {cols}x{rows}: the detected rows of {cols} corners run along image v, not along image u "
            f"(base x); is the board {rows}x{cols}? (COLS counts the inner corners along base x)"
        )
    orders = [grid, grid[::-1, ::-1], grid[::-1, :], grid[:, ::-1]]
    if rows == cols:
        orders += [o.transpose(1, 0, 2) for o in orders]
    size = (gray.shape[1], gray.shape[0])
    ox, oy = origin_mm
    first_square_mm = np.array([ox + square_mm / 2, oy + square_mm / 2])
    for order in orders:
        # Base +x along image +u: this also settles the 180° (and, on a square board, the 90°)
        # turns that the black origin square cannot tell apart when opposite corners match.
        d = np.mean(order[:, -1] - order[:, 0], axis=0)
        if not d[0] > abs(d[1]):
            continue
        pts = order.reshape(-1, 2)
        H = _fit_homography(pts, mm, source)
        J = H[:2, :2] - np.outer(H[:2, 2], H[2, :2])  # linear part at the pixel origin (sign only)
        if np.linalg.det(J) >= 0:
            continue
        u, v = apply_homography(np.linalg.inv(H), first_square_mm)
        iu, iv = int(round(u)), int(round(v))
        if not (0 <= iu < size[0] and 0 <= iv < size[1]):
            continue
        dark = float(gray[iv, iu]) < 0.5 * (float(gray.max()) + float(gray.min()))
        if dark:
            return Calibration.from_points(pts, mm, image_size=size, estimate_distortion=estimate_distortion, source=source)
    raise CalibrationError(
        f"{source}: cannot orient the {cols}x{rows} board: its origin square must be black and the camera in front of the plane"
    )
