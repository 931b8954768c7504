"""Sub-sample refinement of a correlation peak (pure signal maths, shared by vision's clock
alignment and hil.core.evaluation's delay estimate)."""

from __future__ import annotations

import numpy as np


def peak_offset(scores, index: int) -> float:
    """Sub-sample position of a correlation peak relative to `index`, in (-0.5, 0.5): the
    vertex of the parabola through the peak and its two neighbours; 0 where either
    neighbour is missing or the three points do not curve downwards."""
    if not 0 < index < len(scores) - 1:
        return 0.0
    left, centre, right = scores[index - 1], scores[index], scores[index + 1]
    if not (np.isfinite(left) and np.isfinite(right)):
        return 0.0
    curvature = left - 2.0 * centre + right
    return float(0.5 * (left - right) / curvature) if curvature < 0 else 0.0
