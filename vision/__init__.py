"""Optical ground truth: red-dot detection, labelling, calibration, pose, and a synthetic camera."""
