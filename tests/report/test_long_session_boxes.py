"""A long session's boxplots, drawn from its accumulated STATS, are the boxes its per-sample
errors give: same median and quartiles, whiskers at the percentiles themselves (the per-sample
boxes end them at the last error inside)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure

from hil.core.evaluation.stats import compute_stats
from hil.report.figures import _boxes


def test_boxes_from_stats_match_boxes_from_the_errors():
    rng = np.random.default_rng(6)
    series = [rng.standard_t(4, 3000) * 2 + 1, rng.lognormal(0, 1, 3000) - 1]
    fig = Figure()
    a, b = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    _boxes(a, series, ["one", "two"], ["C0", "C1"])
    _boxes(b, [compute_stats(s).to_dict() for s in series], ["one", "two"], ["C0", "C1"])
    ys_a = {round(float(y), 9) for line in a.lines for y in line.get_ydata()}
    ys_b = {round(float(y), 9) for line in b.lines for y in line.get_ydata()}
    for s in series:
        st = compute_stats(s)
        ordered = np.sort(s)
        assert round(st.median, 9) in ys_a and round(st.median, 9) in ys_b
        # from STATS the whiskers end at the percentiles; from the errors, at the last error
        # inside them (matplotlib's rule): the neighbouring order statistic
        assert round(st.p0_35, 9) in ys_b and round(st.p99_65, 9) in ys_b
        inside_lo = ordered[ordered >= st.p0_35][0]
        inside_hi = ordered[ordered <= st.p99_65][-1]
        assert round(float(inside_lo), 9) in ys_a and round(float(inside_hi), 9) in ys_a
    box_a = [np.asarray(p.get_path().vertices)[:, 1] for p in a.patches]
    box_b = [np.asarray(p.get_path().vertices)[:, 1] for p in b.patches]
    for pa, pb in zip(box_a, box_b):
        assert np.isclose(pa.min(), pb.min()) and np.isclose(pa.max(), pb.max())
