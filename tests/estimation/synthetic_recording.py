"""Synthetic raw recordings from the rig model, independent of the emulator: a smooth
trajectory with analytic derivatives, ideal sensors from the frame conventions, then
optional white noise and int16 / 10-bit quantisation."""

import numpy as np

from hil.core.kinematics.planar_3rpr import body_motion, inverse, point_kinematics
from hil.core.rig import gyro_sensor, length_to_pot, specific_force_sensor


def trajectory(t):
    x = 212 + 22 * np.sin(0.9 * t)
    y = 152 + 6 * np.sin(1.7 * t + 0.4)
    g = np.radians(28 + 16 * np.sin(1.3 * t + 1.0))
    xd, yd = 19.8 * np.cos(0.9 * t), 10.2 * np.cos(1.7 * t + 0.4)
    gd = np.radians(16 * 1.3) * np.cos(1.3 * t + 1.0)
    xdd, ydd = -17.82 * np.sin(0.9 * t), -17.34 * np.sin(1.7 * t + 0.4)
    gdd = -np.radians(16 * 1.69) * np.sin(1.3 * t + 1.0)
    return np.stack([x, y, g], -1), np.stack([xd, yd, gd], -1), np.stack([xdd, ydd, gdd], -1)


def make_recording(rig, n=600, rate_hz=57.85, accel_noise_g=0.0, gyro_noise_dps=0.0, seed=0, static=False):
    rng = np.random.default_rng(seed)
    t_s = np.arange(n) / rate_hz
    pose, pd, pdd = trajectory(t_s)
    if static:
        pd, pdd = np.zeros_like(pd), np.zeros_like(pdd)
    angle, rate, _ = body_motion(rig.mechanism, pose, pd, pdd)
    raw = np.zeros((n, len(rig.imus), 6))
    for i, imu in enumerate(rig.imus):
        k = imu.body_index
        acc_mm = point_kinematics(rig.mechanism, pose, pd, pdd, k, imu.mount_point_body_mm)[2]
        f = specific_force_sensor(rig, i, acc_mm / 1000.0, angle[:, k])
        f = f + rng.normal(0, accel_noise_g * 9.80665, f.shape)
        w = gyro_sensor(rig, i, np.degrees(rate[:, k])) + rng.normal(0, gyro_noise_dps, (n, 3))
        raw[:, i, :3] = f / imu.accel_lsb_mps2
        raw[:, i, 3:] = w / imu.gyro_lsb_dps
    raw = np.clip(np.rint(raw), -32768, 32767).astype(np.int16)
    lengths = inverse(rig.mechanism, pose)[0]
    pot = length_to_pot(rig, lengths)
    t_us = np.rint(t_s * 1e6).astype(np.int64) + 1_000_000
    return dict(t_us=t_us, imu_raw=raw, pot_raw=pot, pose=pose, angle_rad=angle, lengths=lengths)
