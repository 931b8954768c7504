"""`hil perf calib3d`: how well 15 synthetic views calibrate a camera, coefficient by coefficient,
with each fitted value's standard deviation (``cv2.calibrateCameraExtended``'s
stdDeviationsIntrinsics), against the issue's figures (focal length within 0.2 %, distortion
within 5 %).

Cases, each 15 views of one board with realistic blur (0.8 px) and read noise (2 DN):

* the rig camera (f = 3000 px at 1280×960, corners at r = 0.27), k1 −0.12, k2 0.08,
  p1 0.0008, p2 −0.0005, k3 0: a 17×12 checkerboard filling 3/4 of the width, tilts ≤ 25°
  (the views before ChArUco), with k3 free and with ``k3="auto"`` (held at 0 when the free
  fit cannot tell it from 0);
* the same camera, the checkerboard smaller (55 % of the width), put into the image corners
  and edges at tilts ≤ 40°;
* the same camera, an 18×13 ChArUco board running off the image (1.1 × its width), tilts ≤ 20°,
  k3 free and auto;
* a wide-field camera (f = 1000 px, same sensor and lens: corners at r = 0.8), checkerboard and
  ChArUco, k3 free.

"reach" is the largest normalised radius r = |x_undistorted − c| / f of a corner in a usable
view: the lens terms k1 r², k2 r⁴, k3 r⁶ are told apart only by how far out they are seen.
"""

from __future__ import annotations

import io
import json
import os
import time
from pathlib import Path

import numpy as np

from hil.host.outputs import check_output_file
from vision.board import board_corners_mm, calibration_views, corner_reaching_views, render_board
from vision.camera import CameraModel
from vision.camera_calibration import STD_NAMES, calibrate_intrinsics, calibrate_intrinsics_charuco
from vision.charuco import CharucoSpec, charuco_texture, charuco_views, render_charuco

TRUE_DIST = (-0.12, 0.08, 0.0008, -0.0005, 0.0)
W, H = 1280, 960
BOARD, SQUARE_MM = (17, 12), 20.0
SPEC = CharucoSpec((18, 13), 20.0, 15.0)
N_VIEWS = 15
BLUR_PX, NOISE_DN = 0.8, 2.0
TARGETS = {"focal_pct": 0.2, "distortion_pct": 5.0}


def _camera(f_px) -> CameraModel:
    """The true intrinsics and lens (its pose is not used: each view places its own)."""
    return CameraModel.looking_at_plane(W, H, 1000.0 / f_px, distance_mm=1000.0, dist_coeffs=TRUE_DIST)


def _checker_origin():
    return -np.array([(BOARD[0] + 1) * SQUARE_MM, (BOARD[1] + 1) * SQUARE_MM]) / 2


def _checker_views(f_px, kind, seed):
    size = np.array([(BOARD[0] + 1) * SQUARE_MM, (BOARD[1] + 1) * SQUARE_MM])
    if kind == "whole":
        return calibration_views(W, H, f_px, TRUE_DIST, (0.0, 0.0), N_VIEWS,
                                 distance_mm=f_px * size[0] / (0.73 * W), max_tilt_deg=25.0, seed=seed)
    return corner_reaching_views(W, H, f_px, TRUE_DIST, size, (0.0, 0.0), N_VIEWS, fill=0.55, max_tilt_deg=40.0, seed=seed)


def _reach(views, corners_base, whole: bool) -> float:
    """Largest normalised radius of a board corner seen in the image (whole boards: only views
    that show every corner)."""
    r = 0.0
    for v in views:
        px = v.project_points(corners_base)
        inside = (px[:, 0] >= 0) & (px[:, 0] <= W - 1) & (px[:, 1] >= 0) & (px[:, 1] <= H - 1)
        if whole and not inside.all():
            continue
        c = v.to_camera(corners_base[inside])
        if len(c):
            r = max(r, float(np.max(np.hypot(c[:, 0], c[:, 1]) / c[:, 2])))
    return r


def _summary(cal, f_px, reach, seconds) -> dict:
    K, d, sd = cal.camera_matrix, cal.dist_coeffs, cal.std_intrinsics
    true = np.array([f_px, f_px, (W - 1) / 2, (H - 1) / 2, *TRUE_DIST])
    fit = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], *d])
    rows = {}
    for i, name in enumerate(STD_NAMES):
        row = {"fitted": float(fit[i]), "true": float(true[i]), "sd": float(sd[i])}
        if true[i] and name not in ("cx", "cy"):
            row["err_pct"] = float((fit[i] / true[i] - 1) * 100)
            row["sd_pct"] = float(sd[i] / abs(true[i]) * 100)
        rows[name] = row
    # the lens displacement field over the image, fitted against true (each about its own centre)
    truth = _camera(f_px)
    u, v = np.meshgrid(np.linspace(0, W - 1, 33), np.linspace(0, H - 1, 25))
    grid = np.stack([u, v], axis=-1)
    true_shift = truth.distort(grid) - grid
    # (the intrinsic fit has no extrinsics yet: the true pose keeps CameraModel's plane map finite)
    fit_shift = CameraModel(W, H, cal.camera_matrix, cal.dist_coeffs, truth.R_cam_base, truth.t_cam_base_mm).distort(grid) - grid
    field = float(np.max(np.linalg.norm(fit_shift - true_shift, axis=-1)) / np.max(np.linalg.norm(true_shift, axis=-1)) * 100)
    coeffs = [rows[n]["err_pct"] for n in ("k1", "k2", "p1", "p2")]
    return {"views": cal.n_views, "rms_px": cal.rms_reprojection_px, "reach_r": reach, "coefficients": rows,
            "k3_held": "k3 held at 0" in cal.source,
            "field_err_pct": field, "fit_s": seconds,
            "focal_met": max(abs(rows["fx"]["err_pct"]), abs(rows["fy"]["err_pct"])) <= TARGETS["focal_pct"],
            "coefficients_met": max(abs(c) for c in coeffs) <= TARGETS["distortion_pct"]}


def run(args) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    cases = [
        ("rig camera f 3000, checkerboard, tilts <= 25 deg (the views before), k3 free", 3000.0, "checker", "whole", "free"),
        ("rig camera f 3000, same views, --k3 auto", 3000.0, "checker", "whole", "auto"),
        ("rig camera f 3000, checkerboard into the corners, tilts <= 40 deg, k3 free", 3000.0, "checker", "corners", "free"),
        ("rig camera f 3000, ChArUco running off the image, tilts <= 20 deg, k3 free", 3000.0, "charuco", "", "free"),
        ("rig camera f 3000, same ChArUco views, --k3 auto", 3000.0, "charuco", "", "auto"),
        ("wide camera f 1000, checkerboard, tilts <= 25 deg, k3 free", 1000.0, "checker", "whole", "free"),
        ("wide camera f 1000, ChArUco running off the image, tilts <= 20 deg, k3 free", 1000.0, "charuco", "", "free"),
    ]
    if args.plot:
        check_output_file(args.plot, hint="choose another name")
    texture = charuco_texture(SPEC)
    out = {"views_per_case": N_VIEWS, "true_dist": TRUE_DIST, "image": [W, H], "cases": {}}
    rendered = {}
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  disable=args.json or args.no_progress, transient=True) as progress:
        task = progress.add_task("calibration cases", total=len(cases))
        for name, f_px, board, kind, k3 in cases:
            key = (f_px, board, kind)
            if key not in rendered:
                if board == "checker":
                    views = _checker_views(f_px, kind, args.seed)
                    images = [render_board(v, _checker_origin(), SQUARE_MM, BOARD, optical_blur_px=BLUR_PX,
                                           read_noise_dn=NOISE_DN, seed=i)[0] for i, v in enumerate(views)]
                    corners = np.column_stack([board_corners_mm(_checker_origin(), SQUARE_MM, BOARD), np.zeros(BOARD[0] * BOARD[1])])
                    reach = _reach(views, corners, whole=True)
                else:
                    origin = (-SPEC.size_mm[0] / 2, SPEC.size_mm[1] / 2)
                    model = _camera(f_px)
                    views = charuco_views(model, SPEC, (0.0, 0.0), N_VIEWS, seed=args.seed)
                    images = [render_charuco(v, origin, SPEC, optical_blur_px=BLUR_PX, read_noise_dn=NOISE_DN, seed=i,
                                             texture=texture) for i, v in enumerate(views)]
                    reach = _reach(views, SPEC.corners_base_mm(origin), whole=False)
                rendered[key] = (images, reach)
            images, reach = rendered[key]
            start = time.perf_counter()
            if board == "checker":
                cal = calibrate_intrinsics(images, BOARD, SQUARE_MM, k3=k3)
            else:
                cal = calibrate_intrinsics_charuco(images, SPEC, k3=k3)
            out["cases"][name] = _summary(cal, f_px, reach, time.perf_counter() - start)
            progress.advance(task)
    out["load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    out["targets"] = TARGETS
    if args.plot:
        Path(args.plot).write_bytes(_plot(out))
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"camera calibration from {N_VIEWS} synthetic views each, 1280x960, lens k1 -0.12 k2 0.08 p1 0.0008 p2 -0.0005 "
          f"k3 0 (error % of the true value, ± one standard deviation in %)")
    for name, c in out["cases"].items():
        co = c["coefficients"]
        cells = [f"{n} {co[n]['err_pct']:+.3f} ±{co[n]['sd_pct']:.3f} %" for n in ("fx", "fy")]
        cells += [f"{n} {co[n]['err_pct']:+.1f} ±{co[n]['sd_pct']:.1f} %" for n in ("k1", "k2", "p1", "p2")]
        cells.append("k3 held at 0" if c["k3_held"] else f"k3 {co['k3']['fitted']:+.3f} ±{co['k3']['sd']:.3f}")
        verdict = ("focal " + ("met" if c["focal_met"] else "NOT met") + ", coefficients "
                   + ("met" if c["coefficients_met"] else "NOT met"))
        print(f"  {name}: {c['views']} views, reach r {c['reach_r']:.3f}, RMS {c['rms_px']:.4f} px; " + ", ".join(cells)
              + f"; lens field {c['field_err_pct']:.2f} %; {verdict}")
    return 0


def _plot(out) -> bytes:
    """Each coefficient's error per case with its ±1 standard deviation bar, the 5 % band shaded."""
    from matplotlib.figure import Figure  # matplotlib takes ~0.8 s to import: only --plot pays it

    names = ("k1", "k2", "p1", "p2")
    cases = list(out["cases"])
    fig = Figure(figsize=(9, 4.8), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(names))
    width = 0.8 / len(cases)
    for i, case in enumerate(cases):
        co = out["cases"][case]["coefficients"]
        err = [co[n]["err_pct"] for n in names]
        sd = [co[n]["sd_pct"] for n in names]
        ax.errorbar(x + (i - (len(cases) - 1) / 2) * width, err, yerr=sd, fmt="o", capsize=3, label=case)
    ax.axhspan(-5, 5, color="tab:green", alpha=0.12, label="within 5 % (the issue's figure)")
    ax.axhline(0, color="black", lw=0.6)
    ax.set_xticks(x, names)
    ax.set_ylabel("error, % of the true value (bar: ±1 standard deviation)")
    ax.set_ylim(-130, 80)
    ax.set_title(f"Lens coefficients from {out['views_per_case']} synthetic views each (1280x960)")
    ax.legend(fontsize=6.5, loc="lower left")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()
