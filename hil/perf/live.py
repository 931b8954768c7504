"""`hil bench live`: the live view's cost and delivery at 500 Hz.

Each run is an emulated session (planar_3rpr_paper, 500 Hz, real time) served by the live view
to one viewer in its own process (hil.perf._live_viewer, a websockets client):

- reading: the viewer reads everything. Delivery = /device/sample messages the viewer got over
  those recorded; latency = viewer receive time - the sample's log time (the session's receipt
  of the frame), both time.time_ns on this machine; the session's loss (device count - recorded).
- stalled: the viewer subscribes, then does not read for `--stall-s` (10 s) of a longer session:
  the recording's loss and the process's peak RSS (VmRSS sampled every 0.2 s) against a session
  without a live view.

Medians over `--runs` are reported (the machine is shared and noisy).
"""

from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from hil.commands import _args
from hil.devices.emulator.device import EmulatorConfig
from hil.host.live import LiveServer
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import trajectory_from_spec
from hil.devices.urls.devices import local_device_url

RATE_HZ = 500.0
RIG = "planar_3rpr_paper"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _session(work: Path, name: str, duration_s: float, live=None, seed: int = 1):
    rig = resolve_rig(RIG)
    if live is not None:
        live.advertise([f"/imu/{imu.name}" for imu in rig.imus] + [f"/actuator/{a.name}" for a in rig.actuators])
    config = SessionConfig(rig=rig, trajectory=trajectory_from_spec(rig, "random", duration_s, seed),
                           out=work / f"{name}.mcap", rate_hz=RATE_HZ,
                           port=local_device_url(rig, EmulatorConfig(seed=seed)), trajectory_spec="random", live=live)
    peak = [_rss_mb()]
    done = threading.Event()

    def watch():
        while not done.wait(0.2):
            peak[0] = max(peak[0], _rss_mb())

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        stats = SessionRunner(config, progress=False).run()
    finally:
        done.set()
        watcher.join()
    lost = None if stats.device_samples_sent is None else stats.device_samples_sent - stats.samples
    return stats, lost, peak[0]


def _with_viewer(work: Path, name: str, duration_s: float, stall_s: float = 0.0) -> dict:
    port = _free_port()
    live = LiveServer("127.0.0.1", port).start()
    out = work / f"{name}.viewer.json"
    viewer = subprocess.Popen([sys.executable, "-m", "hil.perf._live_viewer", live.url, str(out),
                               "--stall-s", str(stall_s)], stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)  # the viewer connects and subscribes before the session streams
        rss_before = _rss_mb()
        stats, lost, peak = _session(work, name, duration_s, live)
        live.drain()
    finally:
        live.close()  # the viewer sees the server go and writes its result
        try:
            viewer.wait(timeout=30)
        except subprocess.TimeoutExpired:
            viewer.kill()
    got = json.loads(out.read_text()) if out.exists() else {"counts": {}, "sample_latency_ms": []}
    lat = sorted(got["sample_latency_ms"])

    def pct(q):
        return lat[min(len(lat) - 1, int(q * len(lat)))] if lat else float("nan")

    return {"samples": stats.samples, "session_loss": lost, "viewer_samples": got["counts"].get("/device/sample", 0),
            "delivery": got["counts"].get("/device/sample", 0) / max(1, stats.samples),
            "latency_p50_ms": pct(0.50), "latency_p99_ms": pct(0.99), "latency_max_ms": lat[-1] if lat else None,
            "live": live.stats.as_dict(), "rss_before_mb": rss_before, "rss_peak_mb": peak}


def run(args) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    res: dict = {"machine_note": "2 shared cores; other work may run concurrently", "rate_hz": RATE_HZ,
                 "runs": args.runs, "reading": [], "baseline": [], "stalled": []}
    with tempfile.TemporaryDirectory(prefix="hil-bench-live-") as tmp:
        work = Path(tmp)
        for i in range(args.runs):
            stats, lost, peak = _session(work, f"base{i}", args.duration)
            res["baseline"].append({"samples": stats.samples, "session_loss": lost, "rss_peak_mb": peak})
            r = _with_viewer(work, f"read{i}", args.duration)
            res["reading"].append(r)
            console.print(f"run {i + 1}/{args.runs}: baseline loss {lost}; with a reading viewer: delivery "
                          f"{100 * r['delivery']:.2f} %, p99 latency {r['latency_p99_ms']:.1f} ms, loss {r['session_loss']}")
        if args.stall_s > 0:
            for i in range(args.stall_runs):
                r = _with_viewer(work, f"stall{i}", args.stall_s + 4.0, stall_s=args.stall_s)
                res["stalled"].append(r)
                console.print(f"stalled run {i + 1}/{args.stall_runs}: loss {r['session_loss']}, RSS "
                              f"{r['rss_before_mb']:.0f} -> peak {r['rss_peak_mb']:.0f} MB, live queue max "
                              f"{r['live']['max_queue']}, outbox overflows {r['live']['viewer_overflows']}")

    def med(rows, key):
        vals = [r[key] for r in rows if r[key] is not None]
        return statistics.median(vals) if vals else None

    res["median"] = {
        "delivery_pct": 100 * med(res["reading"], "delivery"),
        "latency_p99_ms": med(res["reading"], "latency_p99_ms"),
        "latency_p50_ms": med(res["reading"], "latency_p50_ms"),
        "session_loss_with_viewer": med(res["reading"], "session_loss"),
        "session_loss_baseline": med(res["baseline"], "session_loss"),
    }
    if res["stalled"]:
        res["median"].update({
            "stalled_session_loss": med(res["stalled"], "session_loss"),
            "stalled_rss_growth_mb": statistics.median(r["rss_peak_mb"] - r["rss_before_mb"] for r in res["stalled"]),
            "stalled_rss_peak_mb": med(res["stalled"], "rss_peak_mb"),
        })
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        m = res["median"]
        print(f"live view at {RATE_HZ:g} Hz, one reading viewer, median of {args.runs} runs: delivery "
              f"{m['delivery_pct']:.2f} % (target ≥ 99 %), p99 latency {m['latency_p99_ms']:.1f} ms "
              f"(p50 {m['latency_p50_ms']:.1f} ms; target ≤ 20 ms), session loss {m['session_loss_with_viewer']} "
              f"(without live view {m['session_loss_baseline']})")
        if res["stalled"]:
            print(f"viewer stalled {args.stall_s:g} s: session loss {m['stalled_session_loss']}, RSS growth "
                  f"{m['stalled_rss_growth_mb']:.1f} MB (peak {m['stalled_rss_peak_mb']:.0f} MB)")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("live", help="live view at 500 Hz: delivery, latency, session loss; a stalled viewer")
    p.add_argument("--runs", type=_args.count, default=3, help="reading-viewer runs (default 3)")
    p.add_argument("--duration", type=_args.number("seconds", 1.0, 600.0), default=6.0,
                   help="session length of a reading run (default 6 s)")
    p.add_argument("--stall-s", type=_args.number("seconds", 0.0, 600.0), default=10.0,
                   help="how long the stalled viewer stops reading (default 10 s; 0 skips)")
    p.add_argument("--stall-runs", type=_args.count, default=1, help="stalled-viewer runs (default 1)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(func=run)
