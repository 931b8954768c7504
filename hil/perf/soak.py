"""`hil bench soak`: one long emulated session, watched for loss, memory growth and file growth.

A full session (`hil run --emulate` equivalent: the emulator behind a real pty in this process,
4 IMUs, 3 pots, SIM_TRUTH, live estimates, every topic recorded) streams a sine trajectory of
`--minutes` device minutes at `--rate`, with the device clock at `--speed` times wall time. Every
`--every` wall seconds a sampler thread records the process's resident memory (VmRSS of
/proc/self/status), the recording's size on disk (its .part while it is written) and the loss
counters.

Reported:
- loss: samples the device sent that the host did not record, frames lost in sequence gaps,
  decoder errors, and frames the device skipped for a full TX buffer (must all be 0);
- RSS growth: the last RSS sample against the first one after the warm-up (the first 10 % of
  device time, at least 1 s), in % (target: flat within 10 %);
- file growth: bytes per device second, the least-squares slope of size against device time
  after the warm-up, with R² (1 is linear) and the largest deviation from the line in bytes
  (at most a few chunks: the recorder flushes whole compressed chunks).
The temporary recording is deleted unless `--keep DIR` is given.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from hil.commands._args import number, seed as seed_number
from hil.devices.emulator.device import EmulatedDevice, EmulatorConfig
from hil.errors import HilError
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.host.session import SessionConfig, SessionRunner
from hil.core.trajectory import sine_trajectory
from hil.devices.urls.devices import local_device_url

RSS_TARGET_PCT = 10.0
WARMUP_SHARE = 0.10
WARMUP_MIN_S = 1.0


class SoakError(HilError):
    """The soak could not be set up (its output folder)."""


def rss_bytes() -> int:
    """Resident set size of this process, from /proc/self/status (VmRSS, kB)."""
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise SoakError("/proc/self/status has no VmRSS line: the soak needs Linux's procfs")


def _loss(runner: SessionRunner) -> dict:
    st = runner.stats
    client = runner.client
    counters = client.counters if client is not None else None
    dec = dict(counters.decoder) if counters is not None else {}
    return {"frames_lost": counters.frames_lost if counters is not None else 0,
            "decode_errors": sum(v for k, v in dec.items() if k not in ("frames", "bytes", "truncated")),
            "tx_frames_skipped": st.device_status.get("tx_frames_skipped", 0)}


class _Sampler:
    """Polls the running session from a thread: a row every `every_s`, the progress bar often."""

    def __init__(self, runner: SessionRunner, out: Path, every_s: float, progress, task):
        self.runner, self.out, self.every_s = runner, out, every_s
        self.progress, self.task = progress, task
        self.rows: list[dict] = []
        self.wall0 = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="soak-sampler", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sample(final=True)

    def _file_size(self) -> int:
        rec = self.runner.recorder
        for path in ((rec.part_path, rec.path) if rec is not None else (self.out,)):
            try:
                return path.stat().st_size
            except OSError:
                continue
        return 0

    def _backlog(self) -> int:
        """Frames the device client has decoded that the session loop has not handled yet: a host
        that falls behind the device shows here (and in RSS) before anything is lost."""
        client = self.runner.client
        return client.frames.qsize() if client is not None else 0

    def _device_s(self) -> float:
        st = self.runner.stats
        return st.device_elapsed_s if st.first_t_us is not None else 0.0

    def sample(self, final: bool = False) -> dict:
        st = self.runner.stats
        row = {"final": final, "wall_s": round(time.monotonic() - self.wall0, 3), "device_s": round(self._device_s(), 3),
               "samples": st.samples, "rss_bytes": rss_bytes(), "file_bytes": self._file_size(),
               "backlog_frames": self._backlog(), **_loss(self.runner)}
        self.rows.append(row)
        return row

    def _run(self) -> None:
        next_row = time.monotonic()
        while not self._stop.wait(0.5):
            now = time.monotonic()
            if now >= next_row:
                self.sample()
                next_row = now + self.every_s
            st = self.runner.stats
            loss = _loss(self.runner)
            wall = max(now - self.wall0, 1e-9)
            self.progress.update(self.task, completed=self._device_s() / 60.0,
                                 rate=f"{st.achieved_rate_hz:7.1f} Hz", host=f"{st.samples / wall:7.0f} samples/s",
                                 loss=f"lost {loss['frames_lost']} dec {loss['decode_errors']} "
                                      f"skip {loss['tx_frames_skipped']} backlog {self._backlog()}")


def analyse(rows: list[dict], total_device_s: float) -> dict:
    """RSS growth and file growth over the rows after the warm-up (pure)."""
    warmup_s = max(WARMUP_MIN_S, WARMUP_SHARE * total_device_s)
    # the final row is the finished file (summary and index added): not part of the growth
    streaming = [r for r in rows if not r.get("final")]
    after = [r for r in streaming if r["device_s"] >= warmup_s and r["file_bytes"] > 0]
    if len(after) < 2:
        after = [r for r in streaming if r["device_s"] > 0] or rows
    first, last = after[0], after[-1]
    growth_pct = 100.0 * (last["rss_bytes"] - first["rss_bytes"]) / first["rss_bytes"]
    t = np.array([r["device_s"] for r in after], dtype=float)
    size = np.array([r["file_bytes"] for r in after], dtype=float)
    if len(after) >= 2 and np.ptp(t) > 0:
        slope, intercept = np.polyfit(t, size, 1)
        fit = slope * t + intercept
        ss_res = float(np.sum((size - fit) ** 2))
        ss_tot = float(np.sum((size - size.mean()) ** 2))
        r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0
        max_dev = float(np.max(np.abs(size - fit)))
    else:
        slope, r2, max_dev = float("nan"), float("nan"), float("nan")
    return {"warmup_device_s": warmup_s, "rss_first_after_warmup_bytes": first["rss_bytes"],
            "rss_last_bytes": last["rss_bytes"], "rss_growth_pct": growth_pct,
            "rss_max_bytes": max(r["rss_bytes"] for r in rows), "rss_flat": abs(growth_pct) <= RSS_TARGET_PCT,
            "backlog_max_frames": max(r.get("backlog_frames", 0) for r in rows),
            "file_bytes_per_device_s": float(slope), "file_growth_r2": r2, "file_max_deviation_bytes": max_dev,
            "rows_after_warmup": len(after)}


def recording_name(rate_hz: float, minutes: float) -> str:
    return f"soak-{rate_hz:g}hz-{minutes:g}min.mcap"


def run_soak(rig, *, minutes: float, rate_hz: float, speed: float, every_s: float, folder: Path,
             seed: int = 1) -> dict:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    out = folder / recording_name(rate_hz, minutes)
    devices: list[EmulatedDevice] = []

    def factory(rig_, config):
        devices.append(EmulatedDevice(rig_, config))
        return devices[-1]

    cfg = SessionConfig(rig=rig, trajectory=sine_trajectory(rig, minutes * 60.0), out=out, rate_hz=rate_hz,
                        port=local_device_url(rig, EmulatorConfig(seed=seed), speed=speed, factory=factory))
    runner = SessionRunner(cfg, progress=False)
    columns = [TextColumn("soak"), BarColumn(), TextColumn("{task.completed:6.2f}/{task.total:g} device min"),
               TextColumn("{task.fields[rate]}"), TextColumn("{task.fields[host]}"), TextColumn("{task.fields[loss]}"),
               TimeElapsedColumn()]
    error = None
    with Progress(*columns, console=Console(stderr=True), transient=True) as progress:
        task = progress.add_task("soak", total=minutes, rate="", host="", loss="")
        sampler = _Sampler(runner, out, every_s, progress, task)
        sampler.start()
        wall0 = time.monotonic()
        try:
            stats = runner.run()
        except HilError as exc:
            stats, error = runner.stats, str(exc)
        finally:
            sampler.stop()
        wall_s = time.monotonic() - wall0
    loss = _loss(runner)
    sent = devices[0].counters.samples_sent if devices else 0
    loss["samples_not_recorded"] = sent - stats.samples
    total_loss = sum(loss.values())
    device_s = stats.device_elapsed_s
    return {
        "benchmark": "soak", "rate_hz": rate_hz, "minutes_requested": minutes, "speed": speed,
        "device_minutes": device_s / 60.0, "wall_minutes": wall_s / 60.0,
        "achieved_speed": device_s / wall_s if wall_s > 0 else 0.0,
        # 1.0: the host handled each sample as the device clock produced it; above: it fell behind
        "host_lag": stats.streaming_wall_s * speed / device_s if device_s > 0 else None,
        "achieved_rate_hz": stats.achieved_rate_hz, "samples_sent": sent, "samples_recorded": stats.samples,
        "loss": loss, "loss_total": total_loss, "zero_loss": total_loss == 0 and error is None,
        "error": error, "recording": str(out), "recording_bytes": out.stat().st_size if out.exists() else None,
        "sample_every_s": every_s, **analyse(sampler.rows, device_s), "rss_target_pct": RSS_TARGET_PCT,
        "rows": sampler.rows,
    }


def register(subparsers) -> None:
    p = subparsers.add_parser("soak", help="one long emulated session: loss, RSS growth, file growth",
                              description=__doc__.splitlines()[0])
    p.add_argument("--rig", default="planar_3rpr_paper")
    p.add_argument("--minutes", type=number("minutes", 0.05, 24 * 60.0), default=60.0,
                   help="device minutes of streaming (default 60)")
    p.add_argument("--rate", type=number("Hz", 1.0, 2000.0), default=500.0, help="sample rate, Hz (default 500)")
    p.add_argument("--speed", type=number("", 0.1, 100.0), default=4.0,
                   help="device clock vs wall clock (default 4: an hour in 15 minutes)")
    p.add_argument("--every", type=number("seconds", 0.5, 600.0), default=5.0,
                   help="wall seconds between samples of RSS, file size and counters (default 5)")
    p.add_argument("--keep", metavar="DIR", help="record into DIR and keep the recording (default: a temporary folder)")
    p.add_argument("--seed", type=seed_number, default=1)
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.set_defaults(func=main)


def main(args) -> int:
    from rich.console import Console
    from rich.table import Table

    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    rss_bytes()  # refuse at once where there is no procfs
    kwargs = dict(minutes=args.minutes, rate_hz=args.rate, speed=args.speed, every_s=args.every, seed=args.seed)
    if args.keep:
        folder = Path(args.keep)
        if not folder.is_dir():
            raise SoakError(f"--keep {args.keep}: not a directory (create it first)")
        out = folder / recording_name(args.rate, args.minutes)
        for path in (out, out.with_name(out.name + ".part")):
            if path.exists():
                raise SoakError(f"--keep {args.keep}: {path.name} is already there (from an earlier soak); "
                                "move it away or keep into another folder")
        doc = run_soak(rig, folder=folder, **kwargs)
    else:
        with tempfile.TemporaryDirectory(prefix="hil-bench-soak-") as tmp:
            doc = run_soak(rig, folder=Path(tmp), **kwargs)
        doc["recording"] = None
    if args.json:
        print(json.dumps(doc))
        return 0
    table = Table(title=f"soak: {doc['device_minutes']:.2f} device min at {args.rate:g} Hz in "
                        f"{doc['wall_minutes']:.2f} wall min (speed {args.speed:g}, achieved {doc['achieved_speed']:.2f})")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    loss = doc["loss"]
    table.add_row("samples sent / recorded", f"{doc['samples_sent']} / {doc['samples_recorded']}")
    table.add_row("loss (not recorded, seq gaps, decode errors, TX skipped)",
                  f"{loss['samples_not_recorded']}, {loss['frames_lost']}, {loss['decode_errors']}, "
                  f"{loss['tx_frames_skipped']}" + ("" if doc["zero_loss"] else "  NOT zero"))
    table.add_row("RSS after warm-up → last", f"{doc['rss_first_after_warmup_bytes'] / 2**20:.1f} → "
                  f"{doc['rss_last_bytes'] / 2**20:.1f} MiB ({doc['rss_growth_pct']:+.2f} %, target ±{RSS_TARGET_PCT:g} %)")
    table.add_row("file growth", f"{doc['file_bytes_per_device_s'] / 1024:.1f} KiB per device s "
                  f"(R² {doc['file_growth_r2']:.5f})")
    if doc["error"]:
        table.add_row("error", doc["error"])
    Console().print(table)
    return 0
