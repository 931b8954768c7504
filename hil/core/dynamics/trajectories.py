"""The paper's trajectories for the inverse dynamics, in a constrained kind's independent
coordinates (internal units: mm, rad) with their first two time derivatives.

`cone`: the platform normal k = (0.5 cos a, 0.5 sin a, √0.75) (a 30° tilt) sweeping
a ∈ [0, π] at a constant rate over the duration, the height constant (dynamics-3rps-3rrs,
Figs. 5-6: 12 s in case I, 1.2 s in case II). The paper does not say how a(t) starts; a
constant rate is the simplest reading and keeps the forces finite at both ends (the platform is
already turning at t = 0).

`ellipse` (any kind; written for the planar 3-RPR, which has no platform normal): one lap of a
closed smooth curve through the workspace box in the independent coordinates, the first along
cos(2π t/T), the second along sin(2π t/T), the third along sin(4π t/T) (γ swings twice a lap on
the planar bench), each over `fill` of its half-range about the box's centre; its rates and
accelerations in closed form.
"""

from __future__ import annotations

import numpy as np

TRAJECTORIES = ("cone", "ellipse")
# Central differences of the pose in time (s): the pose is a smooth function of t, so the O(h⁴)
# error of the five-point stencil stays far below the forces' own precision.
_DT_S = 1e-3


def cone_normal(t, duration_s, sin_tilt=0.5, cos_tilt=np.sqrt(0.75)):
    """The platform normal (..., 3) at times t: k = (sin β cos a, sin β sin a, cos β) with
    a = π t / duration_s; the paper's β = 30° by default (k = (0.5 cos a, 0.5 sin a, √0.75)).
    `sin_tilt`, `cos_tilt` may be arrays broadcasting with t (a tilt blended in over time)."""
    a = np.pi * np.asarray(t, dtype=float) / duration_s
    sin_tilt, cos_tilt = np.broadcast_arrays(sin_tilt, cos_tilt, a)[:2]
    return np.stack([sin_tilt * np.cos(a), sin_tilt * np.sin(a), np.array(cos_tilt, dtype=float)], axis=-1)


def _normal(t, duration_s):
    return cone_normal(t, duration_s)


def cone(mech, duration_s: float, rate_hz: float, z_mm: float):
    """(t (n,), s (n, 3), ṡ, s̈) for `mech` (a kind with `pose_from_normal`), sampled at
    `rate_hz` from 0 to `duration_s` inclusive; s = the kind's independent coordinates."""
    n = int(round(duration_s * rate_hz)) + 1
    t = np.linspace(0.0, duration_s, n)
    idx = list(mech.independent)

    def s_at(times):
        return mech.pose_from_normal(z_mm, _normal(times, duration_s))[..., idx]

    h = _DT_S * min(1.0, duration_s)
    sm2, sm1, s0, sp1, sp2 = (s_at(t + k * h) for k in (-2, -1, 0, 1, 2))
    s_dot = (sm2 - 8 * sm1 + 8 * sp1 - sp2) / (12 * h)
    s_ddot = (-sm2 + 16 * sm1 - 30 * s0 + 16 * sp1 - sp2) / (12 * h * h)
    return t, s0, s_dot, s_ddot


def ellipse(mech, duration_s: float, rate_hz: float, lo, hi, fill: float = 0.8):
    """(t (n,), s (n, k), ṡ, s̈) for `mech`'s k independent coordinates, sampled at `rate_hz` from
    0 to `duration_s` inclusive: one lap (see the module docstring) inside the box [lo, hi] (k,)
    of those coordinates (internal units: mm, rad)."""
    n = int(round(duration_s * rate_hz)) + 1
    t = np.linspace(0.0, duration_s, n)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre, half = (lo + hi) / 2, fill * (hi - lo) / 2
    w = 2 * np.pi / duration_s
    s, sd, sdd = (np.empty((n, len(centre))) for _ in range(3))
    for j in range(len(centre)):
        # coordinate 0 along cos(ωt), coordinate j ≥ 1 along sin(j ωt)
        f, phase = (1.0, np.pi / 2) if j == 0 else (float(j), 0.0)
        arg = f * w * t + phase
        s[:, j] = centre[j] + half[j] * np.sin(arg)
        sd[:, j] = half[j] * f * w * np.cos(arg)
        sdd[:, j] = -half[j] * (f * w) ** 2 * np.sin(arg)
    return t, s, sd, sdd
