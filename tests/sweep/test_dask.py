"""`hil sweep` on Dask: a LocalCluster of two workers, and a separately started `dask scheduler`
plus `dask worker` on localhost giving the same numbers; the results table against the
metrics.json each worker wrote; resuming; a corpus with a corrupt recording; a killed worker's
task rerun by Dask."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pyarrow = pytest.importorskip("pyarrow")

import cloudpickle  # noqa: E402 - installed with distributed

from hil.cli import main as hil_main  # noqa: E402
from hil.sweep.engine import dask_client, run_tasks  # noqa: E402
from hil.sweep.point import flatten, select  # noqa: E402
from hil.sweep.results import JOURNAL, read_table  # noqa: E402

SPEC = '''rig = "planar_3rpr_paper"
duration_s = 2
repeats = 2
metrics = ["pose.lls3_*.*.rmse", "sampling.*"]
[vary]
rate_hz = [50, 100]
'''


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    (tmp / "spec.toml").write_text(SPEC)
    code = hil_main(["sweep", str(tmp / "spec.toml"), "--out", str(tmp / "out"), "--workers", "2", "--no-progress"])
    assert code == 0
    return tmp


def test_every_run_is_a_row_whose_metrics_are_the_workers_metrics_json(local_sweep):
    table = read_table(local_sweep / "out")
    assert sorted(table["rate_hz"]) == [50.0, 50.0, 100.0, 100.0]
    assert table["status"] == ["ok"] * 4 and all(w.startswith("tcp://") for w in table["worker"])
    patterns = ["pose.lls3_*.*.rmse", "sampling.*"]
    for i, h in enumerate(table["hash"]):
        doc = json.loads((local_sweep / "out" / "runs" / f"{h}.metrics.json").read_text())
        expected = select(flatten({k: v for k, v in doc.items() if k != "source"}), patterns)
        assert expected and {k: table[k][i] for k in expected} == expected
        assert Path(table["recording"][i]).is_file()
    # more samples at the higher rate: the parameter reached the emulator
    n = {r: c for r, c in zip(table["rate_hz"], table["pose.lls3_kalman.x_mm.n"] if "pose.lls3_kalman.x_mm.n" in table
                                else table["sampling.samples"])}
    assert n[100.0] > 1.8 * n[50.0]


def test_rerunning_the_same_command_runs_nothing_again(local_sweep, capfd):
    before = (local_sweep / "out" / JOURNAL).read_text()
    capfd.readouterr()
    code = hil_main(["sweep", str(local_sweep / "spec.toml"), "--out", str(local_sweep / "out"), "--no-progress"])
    assert code == 0
    assert capfd.readouterr().out.startswith("4 runs: 4 already finished, 0 done, 0 failed")
    assert (local_sweep / "out" / JOURNAL).read_text() == before


def test_a_corpus_with_a_corrupt_recording_gives_a_failed_row_with_the_reason(local_sweep, tmp_path):
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    for src in sorted((local_sweep / "out" / "runs").glob("*.mcap"))[:2]:
        (corpus / src.name).write_bytes(src.read_bytes())
    (corpus / "broken.mcap").write_bytes(b"not a recording")
    config = tmp_path / "est.toml"
    config.write_text('[orientation]\nfilter = "complementary"\n[complementary]\ntau = 0.95\n')
    code = hil_main(["sweep", "--recordings", str(corpus), "--config", str(config), "--out", str(tmp_path / "r"),
                     "--workers", "1", "--no-progress"])
    assert code == 0
    table = read_table(tmp_path / "r")
    rows = dict(zip(table["recording_file"], zip(table["status"], table["error"])))
    assert rows["broken.mcap"] == ("failed", f"{corpus / 'broken.mcap'}: not an MCAP recording "
                                             "(it does not start with the MCAP magic)")
    assert [rows[n][0] for n in rows if n != "broken.mcap"] == ["ok", "ok"]


def test_a_separately_started_scheduler_and_worker_give_the_local_clusters_numbers(local_sweep, tmp_path):
    scheduler_file = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__LOGGING__DISTRIBUTED": "error"}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen(dask + ["--scheduler-file", str(scheduler_file), "--port", "0", "--no-dashboard",
                                      "--host", "127.0.0.1"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "1",
                                       "--nthreads", "1", "--no-dashboard"], env=env, cwd=Path(__file__).parents[2],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        spec = tmp_path / "spec.toml"
        spec.write_text(SPEC.replace("repeats = 2", "repeats = 1"))
        code = hil_main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", address, "--no-progress"])
        assert code == 0
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    remote, local = read_table(tmp_path / "out"), read_table(local_sweep / "out")
    assert len(remote["hash"]) == 2 and remote["status"] == ["ok", "ok"]
    for i, h in enumerate(remote["hash"]):
        j = local["hash"].index(h)  # the same run: same hash, same numbers, whichever engine ran it
        assert remote["pose.lls3_kalman.x_mm.rmse"][i] == local["pose.lls3_kalman.x_mm.rmse"][j]


def _dies_the_first_time(task):
    marker = Path(task["marker"])
    if not marker.exists():
        marker.write_text("killed once")
        os._exit(1)  # the worker process dies with the task, as under the OOM killer
    return {"hash": task["hash"], "status": "ok", "pid": os.getpid()}


def test_a_killed_workers_task_is_rerun_by_dask(tmp_path):
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    results = []
    with dask_client(None, 1) as client:
        run_tasks(client, _dies_the_first_time, [{"hash": "k1", "marker": str(tmp_path / "m")}],
                  lambda task, result: results.append(result))
    assert (tmp_path / "m").read_text() == "killed once"
    assert [r["status"] for r in results] == ["ok"]
