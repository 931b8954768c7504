"""The session's synthetic camera records the same frames whatever the number of render workers,
and its per-tile image formation gives the frames the whole-frame model gives."""

import base64
import json

import cv2
import numpy as np
from mcap.reader import make_reader

from hil.host.recording import Recorder
from hil.core.rig import resolve_rig
from hil.host.camera_feed import SyntheticCameraFeed as _SyntheticCameraFeed
from vision.synthetic import Effects, Occlusion, SyntheticCamera, workspace_trajectory

RIG = "rigs/planar_3rpr_paper.toml"


def _record(tmp_path, workers: int, truths):
    path = tmp_path / f"camera-{workers}.mcap"
    with Recorder(path) as rec:
        feed = _SyntheticCameraFeed(resolve_rig(RIG), rec, workers=workers)
        for t_us, pose in truths:
            feed.on_truth(t_us, pose)
        assert feed.close(progress=False) == feed._queued
    images, frame_truths = [], []
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(topics=["/camera/image", "/camera/truth"]):
            doc = json.loads(msg.data)
            if channel.topic == "/camera/image":
                images.append((msg.publish_time, base64.b64decode(doc["data"])))
            else:
                frame_truths.append((msg.publish_time, doc))
    return images, frame_truths


def test_one_and_two_workers_record_identical_frames(tmp_path):
    rig = resolve_rig(RIG)
    pose_at = workspace_trajectory(rig, seed=5)
    # SIM_TRUTH at the paper's 57.85 Hz for 0.2 s: the 60 fps camera interpolates between them.
    t_us = np.round(np.arange(12) * 1e6 / 57.85).astype(int) + 20_136
    truths = [(int(t), pose_at(t * 1e-6)) for t in t_us]
    images_1, truth_1 = _record(tmp_path, 1, truths)
    images_2, truth_2 = _record(tmp_path, 2, truths)
    assert len(images_1) == len(truth_1) == 12  # frames at 0, 1/60, ... ≤ the last truth (0.190 s)
    assert [t for t, _ in images_1] == sorted(t for t, _ in images_1)  # recorded in frame order
    assert images_2 == images_1
    assert truth_2 == truth_1


class _WholeFrameCamera(SyntheticCamera):
    """Illumination, blur and noise applied to the whole drawn frame, as the image formation
    model states it (no precomputed static scene, no per-tile work)."""

    def _image_formation(self, runs, t_s):
        img = cv2.multiply(self._canvas, self._illumination)
        img = cv2.GaussianBlur(img, (0, 0), self.effects.optical_blur_px)
        noise = self._noise_window(img, t_s)
        cv2.accumulateProduct(cv2.LUT(cv2.convertScaleAbs(img), self._sigma_lut), noise, img)
        return img


def test_frames_drawn_tile_by_tile_equal_whole_frame_image_formation():
    rig = resolve_rig(RIG)
    effects = Effects.realistic(n_distractors=6, link_label_distractor=True, line_delay_s=2e-5,
                                occlusions=(Occlusion(2, 0.4, 0.6, offset_mm=4.0),))
    pose_at = workspace_trajectory(rig, seed=2)
    tiled = SyntheticCamera(rig, effects=effects, seed=9)
    whole = _WholeFrameCamera(rig, effects=effects, seed=9)
    for t in [0.0, 3.0, 0.5, 7.25]:  # far-apart poses, out of order; 0.5 s is occluded
        rate = (pose_at(t + 1e-3) - pose_at(t - 1e-3)) / 2e-3
        img, truth = tiled.render(pose_at(t), t, pose_rate=rate)
        ref_img, ref_truth = whole.render(pose_at(t), t, pose_rate=rate)
        np.testing.assert_array_equal(img, ref_img)
        np.testing.assert_array_equal(truth.visible_fraction, ref_truth.visible_fraction)
        # the canvas is back to the static scene for the next frame
        np.testing.assert_array_equal(tiled._canvas, tiled._static)
    assert truth.visible_fraction.min() == 1.0 and 0.0 < tiled.render(pose_at(0.5), 0.5)[1].visible_fraction[1] < 1.0
