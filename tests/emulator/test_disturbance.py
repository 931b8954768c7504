"""The UAV base motion (hil.core.disturbance): its spectrum has the rotor's lines at k·f1 with the
rig's amplitudes, its broadband part the given rms, its derivatives are the motion's own; the
rig file's [disturbance.uav] and its checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from hil.core.disturbance import BROADBAND_LINES, DisturbanceError, UavParams, realise, with_rpm
from hil.core.kinematics.interface import rotation_rpy
from hil.core.rig import RigFileError, loads_rig, resolve_rig

RATE_HZ = 500.0


def _fit_lines(t, x, freqs):
    """Least-squares amplitude (and phase) of each frequency of `freqs` in x(t), with the others."""
    cols = [np.ones_like(t)]
    for f in freqs:
        cols += [np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)]
    c = np.linalg.lstsq(np.column_stack(cols), x, rcond=None)[0]
    return [(math.hypot(c[1 + 2 * k], c[2 + 2 * k]), math.atan2(c[2 + 2 * k], c[1 + 2 * k])) for k in range(len(freqs))]


def test_shipped_rig_gives_the_blade_pass_frequency_and_its_orders():
    uav = resolve_rig("tripod_gimbal").uav
    assert uav.blades * uav.rpm / 60 == uav.f1_hz == 12.0
    assert uav.frequencies_hz == (12.0, 24.0, 36.0)
    assert uav.roll_deg == uav.pitch_deg == (0.5, 0.2, 0.08)


def test_harmonic_lines_have_the_given_amplitudes_and_phases():
    # harmonics alone: a least-squares fit at k·f1 recovers each order's amplitude and phase
    p = UavParams(rpm=5400.0, blades=3, orders=(1, 2, 4), roll_deg=(0.7, 0.3, 0.1), pitch_deg=(0.2, 0.4, 0.05),
                  yaw_deg=(0.0, 0.1, 0.0), heave_mm=(0.02, 0.0, 0.0), roll_phase_deg=(10.0, 20.0, 30.0),
                  pitch_phase_deg=(-40.0, 50.0, 60.0), yaw_phase_deg=(0.0, 0.0, 0.0), heave_phase_deg=(0.0,) * 3,
                  broadband_rms_deg=0.0, manoeuvre_deg=0.0)
    assert p.f1_hz == 270.0
    d = realise(p, np.random.default_rng(0))
    t = np.arange(0, 1.0, 1 / 20000.0)
    m = d.at(t)
    roll, pitch, yaw = np.degrees(m.rpy).T
    heave = m.position_mm[:, 2]
    freqs = [270.0, 540.0, 1080.0]
    for series, amps, phases in ((roll, p.roll_deg, p.roll_phase_deg), (pitch, p.pitch_deg, p.pitch_phase_deg)):
        for (a, ph), want, want_ph in zip(_fit_lines(t, series, freqs), amps, phases):
            assert a == pytest.approx(want, abs=1e-9)
            assert ph == pytest.approx(math.radians(want_ph), abs=1e-7)
    assert _fit_lines(t, yaw, freqs)[1][0] == pytest.approx(0.1, abs=1e-9)
    assert _fit_lines(t, heave, freqs)[0][0] == pytest.approx(0.02, abs=1e-12)


def test_shipped_disturbance_spectrum_lines_and_broadband_rms():
    uav = resolve_rig("tripod_gimbal").uav
    d = realise(uav, np.random.default_rng(4))
    t = np.arange(0, 40.0, 1 / RATE_HZ)
    roll = np.degrees(d.at(t).rpy[:, 0])
    # the lines (Welch, 0.25 Hz bins, Hann): a sine of amplitude A puts A²/2 in its peak's bins
    f, pxx = welch(roll, fs=RATE_HZ, nperseg=2000)
    df = f[1] - f[0]
    for k, amp in zip(uav.orders, uav.roll_deg):
        band = np.abs(f - k * uav.f1_hz) <= 1.0
        power = np.sum(pxx[band]) * df
        assert math.sqrt(2 * power) == pytest.approx(amp, rel=0.05)
        assert f[band][np.argmax(pxx[band])] == pytest.approx(k * uav.f1_hz, abs=df)
    # the broadband part alone: rms as given, its power inside the band
    quiet = realise(UavParams(roll_deg=(0.0,) * 3, pitch_deg=(0.0,) * 3, manoeuvre_deg=0.0), np.random.default_rng(4))
    rest = np.degrees(quiet.at(t).rpy[:, :2])
    assert np.sqrt(np.mean(rest ** 2, axis=0)) == pytest.approx([0.05, 0.05], rel=0.15)
    f, pxx = welch(rest[:, 0], fs=RATE_HZ, nperseg=2000)
    lo, hi = uav.broadband_band_hz
    inside = (f >= lo - 0.5) & (f <= hi + 0.5)
    assert np.sum(pxx[inside]) / np.sum(pxx) > 0.99
    assert quiet.amplitude.shape[-1] >= BROADBAND_LINES


def test_rates_and_accelerations_are_the_motions_own_derivatives():
    d = realise(resolve_rig("tripod_gimbal").uav, np.random.default_rng(1))
    t = np.linspace(0.1, 3.0, 40)
    h = 1e-6
    m, plus, minus = d.at(t), d.at(t + h), d.at(t - h)
    # ω (base frame): the skew part of Rᵀ·dR/dt; α: dω/dt; a: d²p/dt²
    d_rot = (plus.rotation - minus.rotation) / (2 * h)
    w = np.einsum("nji,njk->nik", m.rotation, d_rot)
    np.testing.assert_allclose(np.stack([w[:, 2, 1], w[:, 0, 2], w[:, 1, 0]], axis=1), m.omega, atol=1e-6)
    np.testing.assert_allclose((plus.omega - minus.omega) / (2 * h), m.alpha, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(m.rotation, rotation_rpy(*m.rpy.T), atol=1e-15)


def test_same_generator_same_motion_other_generator_other_broadband():
    uav = resolve_rig("tripod_gimbal").uav
    t = np.linspace(0, 2, 300)
    a = realise(uav, np.random.default_rng(3)).at(t).rpy
    np.testing.assert_array_equal(a, realise(uav, np.random.default_rng(3)).at(t).rpy)
    assert np.abs(a - realise(uav, np.random.default_rng(5)).at(t).rpy).max() > 1e-4


@pytest.mark.parametrize("change, key", [
    (dict(rpm=-1.0), "rpm"), (dict(rpm=float("nan")), "rpm"), (dict(blades=0), "blades"),
    (dict(orders=(1, 1, 2)), "orders"), (dict(roll_deg=(0.5, 0.2)), "roll_deg"),
    (dict(pitch_deg=(0.5, -0.2, 0.1)), "pitch_deg"), (dict(broadband_band_hz=(40.0, 2.0)), "broadband_band_hz"),
    (dict(manoeuvre_deg=90.0), "manoeuvre_deg"),
])
def test_unphysical_parameters_are_refused_naming_the_key(change, key):
    with pytest.raises(DisturbanceError) as err:
        UavParams(**change).checked()
    assert err.value.key == key
    with pytest.raises(DisturbanceError):
        with_rpm(UavParams(), float("nan"))


def test_rig_file_table_is_validated_with_file_and_key():
    text = resolve_rig("tripod_gimbal").source_text
    with pytest.raises(RigFileError, match=r"disturbance\.uav\.pitch_deg: expected shape \[3\], got \[2\]"):
        loads_rig(text.replace("pitch_deg = [0.5, 0.2, 0.08]", "pitch_deg = [0.5, 0.2]"), "x.toml")
    with pytest.raises(RigFileError, match=r"disturbance\.uav\.rpmm"):
        loads_rig(text.replace("rpm = 360.0", "rpmm = 360.0"), "x.toml")
    with pytest.raises(RigFileError, match=r"disturbance\.uav\.broadband_band_hz"):
        loads_rig(text.replace("broadband_band_hz = [2.0, 40.0]", "broadband_band_hz = [40.0, 2.0]"), "x.toml")
    # a planar rig cannot carry a base IMU
    planar = resolve_rig("planar_3rpr_paper").source_text
    imu = '\n[[imus]]\nname = "b"\nbody = "base"\naxes = ["x", "y", "z"]\nmount_point_body_mm = [0, 0, 0]\n' \
          'accel_range_g = 2\ngyro_range_dps = 250\n'
    with pytest.raises(RigFileError, match=r"imus.*body.*'base'"):
        loads_rig(planar + imu, "p.toml")


def test_levelling_the_shipped_disturbance_stays_within_the_tripods_speed_and_stroke():
    # the platform held level in the world (the base's attitude undone, its yaw kept) by inverse
    # kinematics: the joint motion the stabiliser must produce, with a wide margin on the limits
    rig = resolve_rig("tripod_gimbal")
    t = np.arange(0.0, 4.0, 1 / 200.0)
    base = realise(rig.uav, np.random.default_rng(1)).at(t)
    keep_yaw = rotation_rpy(np.zeros_like(t), np.zeros_like(t), base.rpy[:, 2])
    relative = np.einsum("nji,njk->nik", base.rotation, keep_yaw)
    roll = np.arctan2(relative[:, 2, 1], relative[:, 2, 2])
    pitch = np.arcsin(-relative[:, 2, 0])
    pose = np.column_stack([np.zeros((len(t), 2)), np.full(len(t), 100.0), roll, pitch, np.zeros_like(t)])
    lengths = rig.mechanism.lengths(pose)
    assert np.all(np.isfinite(lengths))
    speed = np.abs(np.diff(lengths, axis=0)) * 200.0
    limits = rig.length_limits_mm()
    vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
    assert np.all(speed.max(axis=0) < 0.25 * vmax)  # ~9 mm/s of 100 on the slides
    assert np.all(lengths.min(axis=0) > limits[:, 0] + 5.0) and np.all(lengths.max(axis=0) < limits[:, 1] - 5.0)
    # and the slides do move: the vibration is tens of ADC counts of their 12-bit pots (0.015 mm)
    travel = lengths.max(axis=0) - lengths.min(axis=0)
    assert np.all(travel[:3] > 10 * np.array([a.resolution_mm for a in rig.actuators[:3]]))
