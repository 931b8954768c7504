"""`hil bench firmware`: the paper's Table 2 reproduced by the real firmware on the virtual board.

For each work mode (row of Table 2) the firmware is configured to sample as fast as it can
(period = INFO.min_period_us, so every sample starts as soon as the previous one is done),
runs for at least `--samples` samples, and the rate is 1 / mean time between consecutive
samples from the device's own timestamps (SAMPLE.t_us, or SAMPLE_POTS.t_us in the rows that
read no IMU), as the paper measured it over 1000 measurements. The CPU is simulated cycle by cycle, so the rate is the firmware's, not the
host's; wall-clock speed only changes how long the benchmark takes.

Bus correction: simavr 1.6 ignores TWBR and clocks every I2C bit in 1 µs, while the firmware
runs its bus at 400 kHz (2.5 µs per bit). The virtual board measures how long simavr made the
firmware wait for each TWI operation and counts the bus traffic; the corrected rate replaces
that simulated wait by the same traffic on a real 400 kHz bus (9 bits per byte, one bit per
START or STOP). The firmware busy-waits on the bus, so the difference adds to the loop time one
for one; UART and ADC interrupts that would also run during the longer real waits are not
credited back, so the correction errs on the slow side.

Sensors and actuators come from the emulator's models in lockstep; the legs are driven toward
setpoints 20 mm away so the length controller has work to do. Repeats use different seeds (the
simulation is deterministic per seed); figures are medians over repeats.
"""

from __future__ import annotations

import json
import statistics
import sys
from dataclasses import asdict, dataclass

import numpy as np

from firmware_proto import StreamDecoder, encode_frame, messages as m
from firmware_proto.samples import is_sample
from hil.commands import _args
from hil.core.table2 import PAPER_RATE_HZ, TABLE2
from hil.core.kinematics.interface import check_session_kind
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import DEFAULT_FIRMWARE, VirtualBoard, VirtualBoardError

MODE_NAMES = {mode: row.label for mode, row in TABLE2.items()}
MODE_WORK = {mode: row.work for mode, row in TABLE2.items()}
# Table 2's rows read only what their work needs (CONFIGURE.sensor_mask bits 0-7 IMUs, 8 pots;
# the planar board's 4 IMUs).
_IMUS = int(m.SensorMask.IMU1 | m.SensorMask.IMU2 | m.SensorMask.IMU3 | m.SensorMask.IMU4)
_POTS = int(m.SensorMask.POTS)
_W = m.WorkMode
MODE_SENSORS = {_W.LENGTHS: _POTS, _W.IMUS: _IMUS, _W.LENGTHS_CONTROL: _POTS, _W.LENGTHS_IMUS_CONTROL: _IMUS | _POTS,
                _W.NR: _POTS}
TARGET_FACTOR = 4.0
TARGET_FULL_FRAME_HZ = 400.0  # 4 IMUs + 3 pots + a binary frame (row 4), bus-corrected
SETPOINT_OFFSET_MM = 20.0
BOOT_US = 40_000.0


@dataclass
class ModeRate:
    mode: str
    work: str
    samples: int
    rate_hz: float
    paper_rate_hz: float
    bus_corrected_rate_hz: float
    i2c_extra_us_per_sample: float
    overruns_flagged: int
    sample_message: str  # SAMPLE, or SAMPLE_POTS in rows that read no IMU


def measure_mode(rig, firmware, mode: int, samples: int, seed: int) -> ModeRate:
    """Run one work mode on a fresh virtual board until `samples` + 1 samples (SAMPLE or
    SAMPLE_POTS frames) arrived."""
    board = VirtualBoard(rig, firmware, seed=seed)
    try:
        decoder = StreamDecoder()
        decoder.feed(b"".join(board.advance(BOOT_US)))
        min_period = 100
        targets = [min(a.max_length_mm, max(a.min_length_mm, length + SETPOINT_OFFSET_MM * (1 if k != 1 else -1)))
                   for k, (a, length) in enumerate(zip(rig.actuators, board.plant.state.lengths_mm))]
        seq = 0
        for msg in (m.GetInfo(),
                    m.Configure(period_us=min_period, sensor_mask=MODE_SENSORS.get(mode, _IMUS | _POTS), work_mode=mode,
                                watchdog_ms=0),
                    m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)),
                    m.Start()):
            board.receive(encode_frame(msg, seq))
            seq += 1
        t_us: list[int] = []
        overruns = 0
        kinds: set[str] = set()
        window_start = None
        step_us = 20_000.0
        while len(t_us) < samples + 1:
            for frame in decoder.feed(b"".join(board.advance(board.now_us + step_us))):
                msg = frame.msg
                if isinstance(msg, m.Info) and msg.min_period_us != min_period:
                    raise RuntimeError(f"firmware min_period_us {msg.min_period_us}, expected {min_period}")
                if is_sample(msg) and len(t_us) <= samples:
                    if window_start is None:
                        window_start = board.i2c_timing()
                    t_us.append(msg.t_us)
                    kinds.add(msg.NAME)
                    overruns += bool(msg.state & m.SampleState.OVERRUN)
            if not t_us and board.now_us > BOOT_US + 1e6:
                raise RuntimeError(f"work mode {mode:#x}: no sample within 1 s of START")
        if len(kinds) != 1:
            raise RuntimeError(f"work mode {mode:#x}: mixed sample messages {sorted(kinds)}")
        window_end = board.i2c_timing()
        intervals = np.diff(np.asarray(t_us, dtype=np.int64)) & 0xFFFFFFFF
        mean_us = float(np.mean(intervals))
        # Every sample of a mode does the same bus traffic (one burst read per IMU), so the
        # extra time per sample is the extra time between the snapshots over the IMU-1 burst
        # reads between them; modes without IMUs have no bus traffic while streaming.
        reads = window_end.imu_reads[0] - window_start.imu_reads[0]
        extra_us = (window_end.extra_us - window_start.extra_us) / reads if reads else 0.0
        return ModeRate(
            mode=MODE_NAMES[mode], work=MODE_WORK[mode], samples=len(intervals),
            rate_hz=1e6 / mean_us, paper_rate_hz=PAPER_RATE_HZ[mode],
            bus_corrected_rate_hz=1e6 / (mean_us + extra_us), i2c_extra_us_per_sample=extra_us,
            overruns_flagged=overruns, sample_message=kinds.pop(),
        )
    finally:
        board.close()


def median_rates(runs: list[ModeRate]) -> ModeRate:
    first = runs[0]
    return ModeRate(
        mode=first.mode, work=first.work, samples=first.samples,
        rate_hz=statistics.median(r.rate_hz for r in runs), paper_rate_hz=first.paper_rate_hz,
        bus_corrected_rate_hz=statistics.median(r.bus_corrected_rate_hz for r in runs),
        i2c_extra_us_per_sample=statistics.median(r.i2c_extra_us_per_sample for r in runs),
        overruns_flagged=int(statistics.median(r.overruns_flagged for r in runs)),
        sample_message=first.sample_message,
    )


BUS_NOTE = ("simavr 1.6 ignores TWBR and clocks I2C bits at 1 µs; bus-corrected rates replace the "
            "simulated TWI waits by the same traffic at the firmware's 400 kHz (2.5 µs/bit, 9 bits/byte, "
            "1 bit per START/STOP)")


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    rig = resolve_rig(args.rig)
    check_session_kind(rig.mechanism, args.rig)
    firmware = args.firmware or DEFAULT_FIRMWARE
    modes = list(PAPER_RATE_HZ)
    if args.modes:
        wanted = {s.lower() for s in args.modes.split(",")}
        unknown = wanted - set(MODE_NAMES.values())
        if unknown:
            print(f"hil bench firmware: unknown mode(s) {', '.join(sorted(unknown))}", file=sys.stderr)
            return 2
        modes = [mo for mo in modes if MODE_NAMES[mo] in wanted]
    console = Console(stderr=True)
    results: list[ModeRate] = []
    try:
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TextColumn("{task.fields[last]}"), console=console, transient=args.json) as progress:
            task = progress.add_task("Table 2 on the virtual board", total=len(modes) * args.repeats, last="")
            for mode in modes:
                runs = []
                for r in range(args.repeats):
                    runs.append(measure_mode(rig, firmware, mode, args.samples, seed=args.seed + r))
                    progress.update(task, advance=1,
                                    last=f"row {MODE_NAMES[mode]}: {runs[-1].rate_hz:.1f} Hz "
                                         f"({runs[-1].bus_corrected_rate_hz:.1f} Hz bus-corrected)")
                results.append(median_rates(runs))
    except VirtualBoardError as exc:
        print(f"hil bench firmware: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({
            "firmware": str(firmware), "samples": args.samples, "repeats": args.repeats, "note": BUS_NOTE,
            "modes": [asdict(r) for r in results],
        }, indent=2))
        return 0
    table = Table(title=f"Table 2 on the virtual board ({args.samples} samples, median of {args.repeats} seeds)")
    for col in ("row", "included work", "frame", "rate Hz", "paper Hz", "×paper", "bus-corr. Hz", "×paper", "≥4×"):
        table.add_column(col, justify="left" if col == "included work" else "right")
    for r in results:
        ok = min(r.rate_hz, r.bus_corrected_rate_hz) >= TARGET_FACTOR * r.paper_rate_hz
        table.add_row(r.mode, r.work, r.sample_message, f"{r.rate_hz:.2f}", f"{r.paper_rate_hz:.2f}", f"{r.rate_hz / r.paper_rate_hz:.2f}",
                      f"{r.bus_corrected_rate_hz:.2f}", f"{r.bus_corrected_rate_hz / r.paper_rate_hz:.2f}",
                      "yes" if ok else "no")
    out = Console()
    out.print(table)
    out.print(f"note: {BUS_NOTE}")
    row4 = next((r for r in results if r.mode == "4"), None)
    if row4 is not None:
        verdict = "met" if row4.bus_corrected_rate_hz >= TARGET_FULL_FRAME_HZ else "NOT met"
        out.print(f"4 IMUs + 3 pots + a SAMPLE frame (row 4): {row4.bus_corrected_rate_hz:.1f} Hz bus-corrected; "
                  f"target {TARGET_FULL_FRAME_HZ:.0f} Hz {verdict}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "firmware", help="Table 2 sampling rates of the firmware on the simavr virtual board",
        description=__doc__.splitlines()[0],
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--samples", type=_args.count, default=1000, help="samples per work mode (default 1000)")
    parser.add_argument("--repeats", type=_args.count, default=3, help="seeds per work mode; medians are reported (default 3)")
    parser.add_argument("--seed", type=_args.seed, default=1, help="first seed (default 1)")
    parser.add_argument("--modes", help="comma-separated rows to run, e.g. 1,4,6c (default: all)")
    parser.add_argument("--rig", default="planar_3rpr_paper", help="rig file or name (default planar_3rpr_paper)")
    parser.add_argument("--firmware", help="firmware .elf (default firmware_proto/firmware/build/firmware.elf)")
    parser.set_defaults(func=run)
