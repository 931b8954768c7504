"""ChArUco boards: a checkerboard whose white squares carry ArUco markers, so each corner is
identified by its id. A view needs only part of the board (corners may be cut off by the
image edge), which lets calibration views put corners into the image corners, where the
lens distortion is largest; and a board's orientation on the base plate is read from its
ids, not guessed from a black square.

Board frame (OpenCV's ``CharucoBoard.getChessboardCorners``): origin at the printed board's
top-left outer corner, x along its top edge, y down the page, mm. Lying face up on the base
plate with its top edge along base +x and its top-left corner at ``origin_mm``, a board point
(x, y) is the base point (ox + x, oy − y, 0).

Detection: ``cv2.aruco.CharucoDetector`` (opencv ≥ 4.7), corners refined to sub-pixel by
the detector's own corner refinement. Rendering: the printed board as a texture, sampled
n×n per pixel through the camera model (exact lens and perspective), like vision.board.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vision.board import BACKGROUND_BGR, BLACK_DN, WHITE_DN
from vision.camera import CameraModel, apply_homography
from vision.errors import CalibrationError
from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use

DEFAULT_DICTIONARY = "DICT_5X5_250"
MIN_CORNERS = 6  # per view: fewer identified corners fix too little of a view's pose
TEXTURE_PX_PER_MM = 12.0


@dataclass(frozen=True)
class CharucoSpec:
    squares: tuple[int, int]  # (columns, rows) of squares
    square_mm: float
    marker_mm: float
    dictionary: str = DEFAULT_DICTIONARY

    def __post_init__(self):
        cols, rows = self.squares
        if cols < 3 or rows < 3:
            raise CalibrationError(f"--charuco {cols}x{rows}: a ChArUco board needs at least 3x3 squares")
        if not (np.isfinite(self.square_mm) and self.square_mm > 0):
            raise CalibrationError(f"--square-mm {self.square_mm:g}: the square size must be a positive number of mm")
        if not (np.isfinite(self.marker_mm) and 0 < self.marker_mm < self.square_mm):
            raise CalibrationError(f"--marker-mm {self.marker_mm:g}: the marker must be smaller than the "
                                   f"{self.square_mm:g} mm square")
        if not hasattr(cv2.aruco, self.dictionary) or not self.dictionary.startswith("DICT_"):
            raise CalibrationError(f"--aruco-dict {self.dictionary!r}: not an OpenCV ArUco dictionary (such as {DEFAULT_DICTIONARY})")
        n_markers = (cols * rows) // 2
        size = int(self.dictionary.rsplit("_", 1)[-1]) if self.dictionary.rsplit("_", 1)[-1].isdigit() else 1 << 30
        if n_markers > size:
            raise CalibrationError(f"--charuco {cols}x{rows}: needs {n_markers} markers, --aruco-dict {self.dictionary} has {size}")

    def board(self):
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(tuple(self.squares), float(self.square_mm), float(self.marker_mm), dictionary)

    @property
    def size_mm(self) -> np.ndarray:
        return np.array(self.squares, dtype=float) * self.square_mm

    def corners_board_mm(self) -> np.ndarray:
        """(N, 3) inner corners in the board frame, by id."""
        return np.asarray(self.board().getChessboardCorners(), dtype=float).reshape(-1, 3)

    def corners_base_mm(self, origin_mm) -> np.ndarray:
        """(N, 3) inner corners in the base frame for a board lying face up at ``origin_mm``."""
        c = self.corners_board_mm()
        return np.column_stack([origin_mm[0] + c[:, 0], origin_mm[1] - c[:, 1], np.zeros(len(c))])

    def describe(self) -> str:
        cols, rows = self.squares
        return f"{cols}x{rows} ChArUco board ({self.square_mm:g} mm squares, {self.marker_mm:g} mm {self.dictionary} markers)"


def detect_charuco(image, spec: CharucoSpec, board=None):
    """(ids (K,), corners (K, 2) px) of the identified inner corners, or None below MIN_CORNERS."""
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    board = board if board is not None else spec.board()
    params = cv2.aruco.CharucoParameters()
    detector_params = cv2.aruco.DetectorParameters()
    detector_params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.CharucoDetector(board, params, detector_params)
    corners, ids, _, _ = detector.detectBoard(gray)
    if ids is None or len(ids) < MIN_CORNERS:
        return None
    ids = np.asarray(ids, dtype=int).ravel()
    px = np.asarray(corners, np.float32).reshape(-1, 1, 2)
    # A second refinement with a tight criterion, its window as large as the white margin
    # between a square's corner and its marker allows: a window reaching the marker's edges
    # pulls the corner (the margin is (square − marker)/2, a few px on a small or far board).
    obj = spec.corners_board_mm()[ids, :2]
    Hm, _ = cv2.findHomography(obj, px.reshape(-1, 2).astype(np.float64))
    if Hm is not None:
        margin_mm = (spec.square_mm - spec.marker_mm) / 2
        px_per_mm = _min_scale(Hm, obj)
        # measured on synthetic boards: best at the margin plus a pixel, no better past 5
        half = int(np.clip(round(margin_mm * px_per_mm) + 1, 2, 5))
        px = cv2.cornerSubPix(gray, px, (half, half), (-1, -1),
                              (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4))
    return ids, px.reshape(-1, 2).astype(float)


def _min_scale(H, points_mm) -> float:
    """The smallest local scale (px per mm, the smaller singular value of the homography's
    Jacobian) over the points."""
    x = np.column_stack([points_mm, np.ones(len(points_mm))]) @ H.T
    w = x[:, 2]
    u, v = x[:, 0] / w, x[:, 1] / w
    J = np.stack([np.stack([(H[0, 0] - u * H[2, 0]) / w, (H[0, 1] - u * H[2, 1]) / w], -1),
                  np.stack([(H[1, 0] - v * H[2, 0]) / w, (H[1, 1] - v * H[2, 1]) / w], -1)], axis=1)
    return float(np.min(np.linalg.svd(J, compute_uv=False)))


def charuco_texture(spec: CharucoSpec, px_per_mm: float = TEXTURE_PX_PER_MM) -> np.ndarray:
    """The printed board, grey float32 (rows, cols), BLACK_DN/WHITE_DN, at ``px_per_mm``."""
    w, h = (spec.size_mm * px_per_mm).round().astype(int)
    img = spec.board().generateImage((int(w), int(h)), marginSize=0, borderBits=1)
    return np.where(img > 127, WHITE_DN, BLACK_DN).astype(np.float32)


def render_charuco(camera: CameraModel, origin_mm, spec: CharucoSpec, *, optical_blur_px: float = 0.0,
                   read_noise_dn: float = 0.0, seed: int = 0, samples: int = 4, texture=None):
    """A BGR uint8 frame of the board lying face up at ``origin_mm`` on the plane z = 0, each
    pixel the mean of samples×samples points of the printed board through the camera."""
    tex = charuco_texture(spec) if texture is None else texture
    w, h = camera.image_size
    img = np.empty((h, w, 3), np.float32)
    img[:] = BACKGROUND_BGR
    # only the board's own box of pixels is sampled (its outline projected; the camera may be
    # close enough that the board covers the whole frame)
    ox, oy = origin_mm
    sx, sy = spec.size_mm
    outline = np.array([[ox, oy], [ox + sx, oy], [ox + sx, oy - sy], [ox, oy - sy]])
    edge = np.linspace(0.0, 1.0, 24, endpoint=False)[:, None]
    ring = np.vstack([a + (b - a) * edge for a, b in zip(outline, np.roll(outline, -1, axis=0))])
    ring_px = camera.project_plane(ring)
    if not np.all(np.isfinite(ring_px)):
        ring_px = np.array([[0.0, 0.0], [w - 1.0, h - 1.0]])
    c0, r0 = np.maximum(np.floor(ring_px.min(axis=0)).astype(int) - 1, 0)
    c1, r1 = np.minimum(np.ceil(ring_px.max(axis=0)).astype(int) + 2, (w, h))
    if c1 > c0 and r1 > r0:
        img[r0:r1, c0:c1] = _sample_board(camera, origin_mm, tex, spec, samples, c0, r0, c1, r1)
    if optical_blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), optical_blur_px)
    if read_noise_dn > 0:
        rng = np.random.default_rng([int(seed), 0xC4A])
        img = img + read_noise_dn * rng.standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _sample_board(camera, origin_mm, tex, spec, samples, c0, r0, c1, r1):
    """Pixels [r0, r1) × [c0, c1) of the board over the background, float32 BGR."""
    scale = tex.shape[1] / spec.size_mm[0]
    h, w = r1 - r0, c1 - c0
    U, V = np.meshgrid(np.arange(c0 - 1, c1 + 1, dtype=float), np.arange(r0 - 1, r1 + 1, dtype=float))
    # Pixel → plane is smooth: solved at the pixel centres only, and carried to the sub-pixel
    # samples by its local derivative (second order in a half pixel, ~1e-6 px, as vision.board)
    plane = apply_homography(np.linalg.inv(camera.plane_to_undistorted), camera.undistort(np.stack([U, V], axis=-1)))
    tx = ((plane[..., 0] - origin_mm[0]) * scale - 0.5).astype(np.float32)  # texture pixel centres at (i + ½)/scale mm
    ty = ((origin_mm[1] - plane[..., 1]) * scale - 0.5).astype(np.float32)
    centre_x, centre_y = tx[1:-1, 1:-1], ty[1:-1, 1:-1]
    dx_du, dy_du = (tx[1:-1, 2:] - tx[1:-1, :-2]) / 2, (ty[1:-1, 2:] - ty[1:-1, :-2]) / 2
    dx_dv, dy_dv = (tx[2:, 1:-1] - tx[:-2, 1:-1]) / 2, (ty[2:, 1:-1] - ty[:-2, 1:-1]) / 2
    offsets = (np.arange(samples) + 0.5) / samples - 0.5
    acc = np.zeros((h, w), np.float32)
    cover = np.zeros((h, w), np.float32)
    for dv in offsets:
        for du in offsets:
            mx = centre_x + np.float32(du) * dx_du + np.float32(dv) * dx_dv
            my = centre_y + np.float32(du) * dy_du + np.float32(dv) * dy_dv
            acc += cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
            cover += (mx >= -0.5) & (mx <= tex.shape[1] - 0.5) & (my >= -0.5) & (my <= tex.shape[0] - 0.5)
    acc /= samples * samples
    cover /= samples * samples
    return acc[..., None] + (1.0 - cover)[..., None] * np.asarray(BACKGROUND_BGR, np.float32)


def charuco_views(model: CameraModel, spec: CharucoSpec, board_centre_mm, n_views: int, *, fill: float = 1.1,
                  max_tilt_deg: float = 20.0, seed: int = 0) -> list[CameraModel]:
    """``n_views`` cameras of ``model``'s intrinsics looking at the board from seeded tilts,
    turns and places, so close that the board is ``fill`` times the image width: it runs off
    the frame, and its corners reach into the image corners (which a whole-board checkerboard
    view cannot, at the same tilts). Tilts past ~20° cost more than they give: the
    foreshortened corners localise worse (8 views at 640x480: 0.030 px RMS at 20°, 0.073 px
    at 35°, and k2's standard deviation 2.4 times larger)."""
    rng = np.random.default_rng([int(seed), 0xC4B])
    f = model.camera_matrix[0, 0]
    w, h = model.image_size
    d0 = f * spec.size_mm[0] / (fill * w)
    cams = []
    for _ in range(int(n_views)):
        d = d0 * rng.uniform(0.9, 1.1)
        half_view_mm = np.array([w, h]) / 2 * d / f
        reach = np.maximum(spec.size_mm / 2 - half_view_mm * 0.5, 0.0)
        cams.append(CameraModel.looking_at_plane(
            w, h, d / f, look_at_base_mm=np.asarray(board_centre_mm, float) + rng.uniform(-1, 1, 2) * reach,
            distance_mm=d, roll_deg=rng.uniform(-15, 15), tilt_x_deg=rng.uniform(-max_tilt_deg, max_tilt_deg),
            tilt_y_deg=rng.uniform(-max_tilt_deg, max_tilt_deg), dist_coeffs=model.dist_coeffs,
            principal_offset_px=(model.camera_matrix[0, 2] - (w - 1) / 2, model.camera_matrix[1, 2] - (h - 1) / 2)))
    return cams
