"""ups_angle.h, the 6-UPS firmware's division-free angle of a unit vector, against atan2 in
double precision on the host: the header compiled with the host's C compiler (IEEE single
precision as avr-libc's, no contraction into fused multiply-adds) and called over a dense grid of
float-rounded unit vectors, scaled ones, the axes, signed zeros and NaN."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

# the header alone: no avr-gcc, simavr or board library needed
FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware_proto" / "firmware"
# the header's documented bounds
UNIT_ULP = 2.5
SCALED_ABS_RAD = 4.1e-7

_SHIM = """
#include "ups_angle.h"
void angles(const float *s, const float *c, float *out, int n)
{
    for (int i = 0; i < n; i++) {
        out[i] = ups_angle(s[i], c[i]);
    }
}
"""


@pytest.fixture(scope="module")
def ups_angle(tmp_path_factory):
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no host C compiler")
    out = tmp_path_factory.mktemp("ups_angle")
    (out / "shim.c").write_text(_SHIM)
    lib_path = out / "libups_angle.so"
    subprocess.run([compiler, "-std=c99", "-O2", "-fno-fast-math", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
                    "-shared", "-fPIC", f"-I{FIRMWARE_DIR}", "-o", str(lib_path), str(out / "shim.c")],
                   check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(lib_path))
    pointer = ctypes.POINTER(ctypes.c_float)

    def call(s, c):
        s = np.ascontiguousarray(s, dtype=np.float32)
        c = np.ascontiguousarray(c, dtype=np.float32)
        result = np.empty_like(s)
        lib.angles(s.ctypes.data_as(pointer), c.ctypes.data_as(pointer), result.ctypes.data_as(pointer), len(s))
        return result

    return call


def _ulp_error(result, s, c):
    exact = np.arctan2(s.astype(np.float64), c.astype(np.float64))
    ulp = np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)
    return np.abs(result.astype(np.float64) - exact) / ulp, np.abs(result.astype(np.float64) - exact)


def _grid(n=1_000_003):
    # includes every octant boundary and table step; odd n keeps the points off a regular pattern
    return np.linspace(-np.pi, np.pi, n)


def test_angle_of_a_float_rounded_unit_vector_is_within_its_ulp_bound(ups_angle):
    theta = _grid()
    s, c = np.sin(theta).astype(np.float32), np.cos(theta).astype(np.float32)
    ulps, _ = _ulp_error(ups_angle(s, c), s, c)
    assert ulps.max() <= UNIT_ULP


def test_angle_of_random_unit_vectors_is_within_its_ulp_bound(ups_angle):
    rng = np.random.default_rng(11)
    v = rng.normal(size=(200_000, 2))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    s, c = v[:, 0].astype(np.float32), v[:, 1].astype(np.float32)
    ulps, _ = _ulp_error(ups_angle(s, c), s, c)
    assert ulps.max() <= UNIT_ULP


@pytest.mark.parametrize("norm2_error", [-1e-6, -2.4e-7, 2.4e-7, 1e-6])
def test_angle_of_a_nearly_unit_vector_is_within_its_absolute_bound(ups_angle, norm2_error):
    # the estimators' sines and cosines are normalised in float: |s^2 + c^2 - 1| of a few ulp
    theta = _grid(400_001)
    rho = np.sqrt(1.0 + norm2_error)
    s, c = (rho * np.sin(theta)).astype(np.float32), (rho * np.cos(theta)).astype(np.float32)
    _, abs_err = _ulp_error(ups_angle(s, c), s, c)
    assert abs_err.max() <= SCALED_ABS_RAD


def test_axes_and_signed_zeros_follow_atan2f(ups_angle):
    s = np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 0.0, 0.0], dtype=np.float32)
    c = np.array([1.0, 1.0, -1.0, -1.0, 0.0, 0.0, 0.0, -0.0], dtype=np.float32)
    result = ups_angle(s, c)
    expected = np.arctan2(s, c)  # 0, -0, pi, -pi, pi/2, -pi/2, 0, pi
    np.testing.assert_allclose(result, expected, rtol=0, atol=2.5e-7)
    assert np.array_equal(np.signbit(result), np.signbit(expected))


def test_nan_gives_nan(ups_angle):
    s = np.array([np.nan, 0.5, np.nan], dtype=np.float32)
    c = np.array([0.5, np.nan, np.nan], dtype=np.float32)
    assert np.isnan(ups_angle(s, c)).all()
