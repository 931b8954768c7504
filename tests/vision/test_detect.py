import numpy as np
import pytest

from vision.detect import DetectorConfig, red_weight, refine_window, search_frame
from vision.synthetic import Effects, SyntheticCamera


def random_poses(rig, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.array([rig.workspace[k][0] for k in ("x_mm", "y_mm", "gamma_deg")])
    hi = np.array([rig.workspace[k][1] for k in ("x_mm", "y_mm", "gamma_deg")])
    return rng.uniform(lo, hi, (n, 3))


@pytest.mark.parametrize("radius_px", [4.0, 6.0, 8.0])
def test_clean_marker_centroids_are_unbiased_to_hundredths_of_a_pixel(rig, workspace_camera, radius_px):
    mm_per_px = rig.camera.marker_diameter_mm / 2 / radius_px
    # A camera square to the plane images each disc as a circle centred on the joint's
    # projection, so the projection is the exact truth (no perspective shift).
    camera = workspace_camera(int(200 / mm_per_px), int(110 / mm_per_px), mm_per_px=mm_per_px)
    cam = SyntheticCamera(rig, camera=camera, effects=Effects(draw_links=False), seed=5)
    cfg = DetectorConfig(marker_radius_px=radius_px)
    rng = np.random.default_rng(2)
    errors = []
    for pose in random_poses(rig, 60, seed=int(radius_px)):
        img, truth = cam.render(pose, 0.0)
        for k in range(3):
            start = truth.projected_px[k] + rng.uniform(-3, 3, 2)
            blob = refine_window(img, start, cfg)
            assert blob is not None
            errors.append((blob.u_px, blob.v_px) - truth.projected_px[k])
    errors = np.array(errors)
    bias = np.abs(errors.mean(axis=0))
    rms = np.sqrt((errors**2).mean(axis=0))
    assert np.all(bias < 0.02), bias
    assert np.all(rms < 0.05), rms


def test_full_frame_search_finds_exactly_the_markers_among_non_marker_red_shapes(rig, workspace_camera):
    camera = workspace_camera(900, 560)
    cam = SyntheticCamera(rig, camera=camera, effects=Effects.realistic(n_distractors=12), seed=9)
    cfg = DetectorConfig(marker_radius_px=rig.camera.marker_diameter_mm / 2 / rig.camera.mm_per_px)
    img, truth = cam.render((210.0, 150.0, 30.0), 0.0)
    found = np.array([[b.u_px, b.v_px] for b in search_frame(img, cfg)])
    # Every marker is found, to a tenth of a pixel under noise, blur and JPEG.
    d = np.hypot(*(found[:, None, :] - truth.markers_px[None]).transpose(2, 0, 1))
    assert np.all(d.min(axis=0) < 0.1)
    # Marker-like red dots are kept (only the platform geometry can reject them); strips,
    # large areas and specks are rejected by area and elongation.
    kinds = [kind for kind, _ in cam.distractors]
    assert len(kinds) == 12 and {"strip", "area", "speck"} <= set(kinds)
    dots = np.array([c for kind, c in cam.distractors if kind == "dot"])
    assert len(found) == 3 + len(dots)
    d = np.hypot(*(found[:, None, :] - dots[None]).transpose(2, 0, 1))
    assert np.all(d.min(axis=0) < 0.5)


@pytest.mark.parametrize("bgr", [(40, 30, 210), (110, 30, 200), (30, 100, 200)])
def test_red_weight_needs_no_hue_so_crimson_and_orange_reds_both_count(bgr):
    # Hue of (110, 30, 200) is about 340° and of (30, 100, 200) about 25°: either side of
    # the wrap-around that breaks a naive hue threshold.
    img = np.zeros((3, 3, 3), np.uint8)
    img[:] = (180, 180, 180)
    img[1, 1] = bgr
    w = red_weight(img)
    assert w[1, 1] == bgr[2] - max(bgr[0], bgr[1])
    assert w[0, 0] == 0


def test_fast_jpeg_decoding_keeps_marker_centroids_unbiased(rig, workspace_camera):
    import cv2

    from vision.avi_mjpeg import decode_jpeg

    cam = SyntheticCamera(rig, camera=workspace_camera(), effects=Effects.realistic(jpeg_quality=None), seed=8)
    cfg = DetectorConfig(marker_radius_px=rig.camera.marker_diameter_mm / 2 / rig.camera.mm_per_px)
    fast, accurate = [], []
    for pose in random_poses(rig, 25, seed=3):
        img, truth = cam.render(pose, 0.0)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        for decoded, errors in ((decode_jpeg(buf.tobytes())[0], fast), (cv2.imdecode(buf, cv2.IMREAD_COLOR), accurate)):
            for k in range(3):
                blob = refine_window(decoded, truth.markers_px[k], cfg)
                errors.append((blob.u_px, blob.v_px) - truth.markers_px[k])
    fast, accurate = np.array(fast), np.array(accurate)
    assert np.all(np.abs(fast.mean(axis=0) - accurate.mean(axis=0)) < 0.01)
    assert np.all(np.sqrt((fast**2).mean(axis=0)) < 0.05)


def test_corrupt_jpeg_bytes_are_reported_not_raised():
    from vision.avi_mjpeg import decode_jpeg

    image, reason = decode_jpeg(b"\xff\xd8" + bytes(500))
    assert image is None and "could not be decoded" in reason
