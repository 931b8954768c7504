"""Bad input to `hil sweep` and `hil report --sweep`: each refused in one line before any work
starts (no cluster started, no results folder made), naming the file, key or option."""

from __future__ import annotations

import json
from pathlib import Path

from tests.badinput.conftest import Case, check_case, parametrize

HEAD = 'rig = "planar_3rpr_paper"\nduration_s = 2\n'


def spec(text: str, name: str = "spec.toml"):
    def setup(tmp: Path) -> None:
        (tmp / name).write_text(text, encoding="utf-8")
    return setup


def with_folder(files: dict[str, str], then=None):
    def setup(tmp: Path) -> None:
        for rel, text in files.items():
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        if then is not None:
            then(tmp)
    return setup


RUN = ["sweep", "spec.toml", "--out", "out", "--no-progress"]
KNOWN = ("rate_hz, duration_s, trajectory, trajectory_seed, seed, work_mode, noise_scale, joint_error_mm, "
         "geometry_seed, jitter_us, device_speedup, camera, orientation.filter, orientation.attitude, "
         "orientation.accel_min_g, orientation.max_dt_s, orientation.dead_imu_hold_s, complementary.tau, kalman.q, "
         "kalman.r, kalman.p0, kalman.variant, mahony.k_p, mahony.k_i, lls.leg_sets, lls.cond_limit, nr.iterations, "
         "nr.initial_iterations, nr.initial_guess, nr.tol_mm, nr.reuse_limit_mm, kalman.q_scale, kalman.r_scale")

CASES = [
    Case("typo-parameter", RUN, f"hil: error: spec.toml: vary.rate_hx: unknown parameter 'rate_hx' (known: {KNOWN})",
         setup=spec(HEAD + "[vary]\nrate_hx = [50, 100]\n")),
    Case("typo-estimator-key", RUN,
         f"hil: error: spec.toml: vary.complementary.tua: unknown parameter 'complementary.tua' (known: {KNOWN})",
         setup=spec(HEAD + '[vary]\n"complementary.tua" = [0.9]\n')),
    Case("unknown-spec-key", RUN,
         "hil: error: spec.toml: repeat: unknown key (spec keys: rig, repeats, sampling, points, sampling_seed, "
         f"metrics, report_metrics, estimator, keep_recordings, vary; parameters: {KNOWN})",
         setup=spec(HEAD + "repeat = 3\n")),
    Case("nan-rate", RUN, "hil: error: spec.toml: vary.rate_hz: must be a finite number of Hz in [1, 10000], got 'nan'",
         setup=spec(HEAD + "[vary]\nrate_hz = [50, nan]\n")),
    Case("nan-tau", RUN, "hil: error: spec.toml: complementary.tau: nan is outside (0, 1): eq. (4) needs 0 < tau < 1",
         setup=spec(HEAD + '[vary]\n"complementary.tau" = [nan]\n')),
    Case("tau-outside", RUN, "hil: error: spec.toml: complementary.tau: 1.5 is outside (0, 1): eq. (4) needs 0 < tau < 1",
         setup=spec(HEAD + '[vary]\n"complementary.tau" = [0.9, 1.5]\n')),
    Case("nan-scale", RUN, "hil: error: spec.toml: vary.kalman.q_scale: must be a finite number in (0, 1e+06], got 'nan'",
         setup=spec(HEAD + '[vary]\n"kalman.q_scale" = [nan]\n')),
    Case("empty-grid", RUN, "hil: error: spec.toml: vary.rate_hz: empty list of values",
         setup=spec(HEAD + "[vary]\nrate_hz = []\n")),
    Case("empty-range", RUN, "hil: error: spec.toml: vary.rate_hz: empty range: min 400 is not below max 25",
         setup=spec(HEAD + "[vary]\nrate_hz = {min = 400, max = 25, steps = 3}\n")),
    Case("range-without-steps", RUN, "hil: error: spec.toml: vary.rate_hz.steps: a grid range needs steps, an integer ≥ 2",
         setup=spec(HEAD + "[vary]\nrate_hz = {min = 25, max = 400}\n")),
    Case("rate-beyond-the-device", RUN,
         "hil: error: spec.toml: vary.rate_hz: must be a finite number of Hz in [1, 10000], got '20000'",
         setup=spec(HEAD + "[vary]\nrate_hz = [100, 20000]\n")),
    Case("joint-error-beyond-limits", RUN,
         "hil: error: spec.toml: vary.joint_error_mm.max: must be a finite number of mm in [0, 50], got '80'",
         setup=spec(HEAD + 'sampling = "lhs"\npoints = 4\n[vary]\njoint_error_mm = {min = 0, max = 80}\n')),
    Case("leg-set-of-another-rig", RUN,
         "hil: error: spec.toml: lls.leg_sets: [1, 4]: need ≥ 2 distinct legs out of 1, 2, 3",
         setup=spec(HEAD + '[vary]\n"lls.leg_sets" = [[1, 3], [1, 4]]\n')),
    Case("work-mode-not-in-table-2", RUN,
         "hil: error: spec.toml: work_mode: must be a work mode of the paper's Table 2: 1, 2, 3, 4, 0x5A, 0x5B, 0x5C, 0x6A, 0x6B, 0x6C, 7, got '12'",
         setup=spec(HEAD + "work_mode = 12\n")),
    Case("camera-not-a-boolean", RUN, "hil: error: spec.toml: camera: must be true or false, got '1'",
         setup=spec(HEAD + "camera = 1\n")),
    Case("missing-base-estimator", RUN,
         "hil: error: spec.toml: estimator: est.toml: (file): cannot read: No such file or directory",
         setup=spec(HEAD + 'estimator = "est.toml"\n')),
    Case("metric-section-typo", RUN,
         "hil: error: spec.toml: metrics: 'pos.*.rmse': metrics.json has no section 'pos' "
         "(its sections: pose, orientation, delay, lengths, sampling, invalid_samples)",
         setup=spec(HEAD + 'metrics = ["pos.*.rmse"]\n')),
    Case("missing-rig", RUN,
         # the list of shipped rigs grows with the kinds
         r"re:hil: error: spec\.toml: rig: planar_3rpr_papr: \(file\): no such rig file, nor a rig of that name in "
         r"rigs/; did you mean planar_3rpr_paper\? the shipped rigs are .*planar_3rpr_paper, .*",
         setup=spec('rig = "planar_3rpr_papr"\n')),
    Case("no-rig", RUN, "hil: error: spec.toml: rig: missing: the rig file or name in rigs/ the sweep runs",
         setup=spec("duration_s = 2\n")),
    Case("malformed-spec", RUN,
         "re:hil: error: spec\\.toml: \\(syntax\\): not valid TOML: .*",
         setup=spec('rig = "planar_3rpr_paper\n')),
    Case("missing-spec", RUN, "hil: error: spec.toml: (file): cannot read sweep spec: No such file or directory"),
    Case("lhs-without-points", RUN,
         "hil: error: spec.toml: points: 0: lhs sampling needs points, an integer in [1, 1000000]",
         setup=spec(HEAD + 'sampling = "lhs"\n[vary]\nrate_hz = {min = 25, max = 400}\n')),
    Case("out-is-a-file", RUN, "hil: error: --out out: exists and is not a folder",
         setup=with_folder({"spec.toml": HEAD, "out": "my notes\n"})),
    Case("out-is-someone-elses-folder", RUN,
         "hil: error: --out out: exists and is not a sweep's results folder (no sweep.json); "
         "give a new or empty folder, nothing in it is replaced",
         setup=with_folder({"spec.toml": HEAD, "out/thesis.tex": "\\begin{document}\n"})),
    Case("out-holds-another-sweep", RUN,
         "hil: error: --out out: holds the results of another sweep (its spec differ: spec_sha256); "
         "give another --out, its results are not replaced",
         setup=with_folder({"spec.toml": HEAD, "out/rows.jsonl": "",
                            "out/sweep.json": json.dumps({"mode": "spec", "spec_sha256": "0" * 64})})),
    Case("no-out", ["sweep", "spec.toml"], "hil: error: --out DIR is required: the results folder every worker writes to",
         setup=spec(HEAD)),
    Case("unreachable-scheduler", RUN + ["--scheduler", "tcp://127.0.0.1:1"],
         "hil: error: --scheduler tcp://127.0.0.1:1: cannot reach the Dask scheduler within 5 s: "
         "Timed out trying to connect to tcp://127.0.0.1:1 after 5 s",
         setup=spec(HEAD + "[vary]\nrate_hz = [50]\n")),
    Case("scheduler-typo", RUN + ["--scheduler", "127.0.0.1:8786"],
         "hil sweep: error: argument --scheduler: must be a Dask scheduler address such as tcp://HOST:8786, "
         "got '127.0.0.1:8786'", setup=spec(HEAD)),
    Case("missing-recordings", ["sweep", "--recordings", "corpus", "--out", "out"],
         "hil: error: --recordings corpus: no such folder"),
    Case("empty-recordings", ["sweep", "--recordings", "corpus", "--out", "out"],
         "hil: error: --recordings corpus: no recording (*.mcap) found",
         setup=with_folder({"corpus/notes.txt": "x\n"})),
    Case("missing-config", ["sweep", "--recordings", "corpus", "--config", "est.toml", "--out", "out"],
         "hil: error: --config est.toml: (file): cannot read: No such file or directory",
         setup=with_folder({"corpus/a.mcap": "x\n"})),
    Case("bad-config", ["sweep", "--recordings", "corpus", "--config", "est.toml", "--out", "out"],
         "hil: error: --config est.toml: complementary.tau: must be finite, got nan",
         setup=with_folder({"corpus/a.mcap": "x\n", "est.toml": "[complementary]\ntau = nan\n"})),
    Case("perf-workers-typo", ["perf", "sweep", "--workers", "1,two"],
         "hil perf sweep: error: argument --workers: must be comma-separated worker counts in [1, 256], got '1,two'"),
    Case("perf-nan-duration", ["perf", "sweep", "--duration", "nan"],
         "hil perf sweep: error: argument --duration: must be a finite number of seconds in [0.01, 14400], got 'nan'"),
    Case("perf-nan-rate", ["perf", "sweep", "--rate", "nan"],
         "hil perf sweep: error: argument --rate: must be a finite number of Hz in [1, 10000], got 'nan'"),
    Case("report-not-a-sweep", ["report", "--sweep", "corpus", "--out", "rep"],
         "hil: error: corpus: no sweep.json: not a sweep's results folder", setup=with_folder({"corpus/a.mcap": "x\n"})),
]


@parametrize(CASES)
def test_bad_sweep_input_is_one_line_and_changes_nothing(case, tmp_path, capfd):
    check_case(case, tmp_path, capfd)
