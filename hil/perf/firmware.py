"""`hil bench firmware`: the paper's Table 2 reproduced by the real firmware on the virtual board.

For the planar 3-RPR the rows are the paper's, beside its figures; for another rig
(`--rig stewart_6ups_bench`, `rps3_bench`) the same work modes with the rig's counts
(hil.perf.firmware_rows), on the firmware built for that rig's generated configuration
(`make -C firmware_proto/firmware RIG=name`); rows its firmware does not implement are listed
as refused.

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

I2C limit: the fastest rate the same bus traffic allows on a real 400 kHz bus if the firmware
did nothing else (1 / the real bus time per sample), beside each row that reads IMUs.

Sensors and actuators come from the emulator's models in lockstep; the legs are driven toward
setpoints 20 mm away so the length controller has work to do. Repeats use different seeds (the
simulation is deterministic per seed); figures are medians over repeats.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from firmware_proto import StreamDecoder, encode_frame, messages as m
from firmware_proto.samples import is_sample
from hil.commands import _args
from hil.core.rig import resolve_rig
from hil.devices.virtual_board import VirtualBoard, VirtualBoardError, firmware_for_rig
from hil.errors import HilError
from hil.perf import firmware_paper
from hil.perf.firmware_rows import BenchRow, select_rows, setpoint_offset_mm, targets_for_rig

TARGET_FACTOR = 4.0  # the paper's rows: at least 4x its rates
SETPOINT_OFFSET_MM = 20.0
BOOT_US = 40_000.0


class FirmwareBenchError(HilError):
    """A `hil bench firmware` option the rig or its firmware cannot serve."""


@dataclass
class ModeRate:
    mode: str
    work: str
    samples: int
    rate_hz: float
    paper_rate_hz: float | None
    bus_corrected_rate_hz: float
    i2c_extra_us_per_sample: float
    i2c_bus_us_per_sample: float  # the same traffic on a real 400 kHz bus
    i2c_limit_hz: float | None  # 1 / i2c_bus_us_per_sample: the bus alone; None without IMU reads
    overruns_flagged: int
    sample_message: str  # SAMPLE, or SAMPLE_POTS in rows that read no IMU
    onboard_compute_us: float | None = None  # median ONBOARD.compute_us: the on-board work alone (rows 5-7)


class RowRefused(Exception):
    """The firmware NACKed the row's CONFIGURE (a row its rig's build does not implement)."""


def sensor_mask(rig, row: BenchRow) -> int:
    """CONFIGURE.sensor_mask for a row: the rig's IMUs (bits 0-7) where the row reads them, the
    pots (bit 8) where it reads lengths; Table 2's rows read only what their work needs."""
    imus = (1 << len(rig.imus)) - 1 if row.reads_imus else 0
    return imus | (int(m.SensorMask.POTS) if row.reads_pots else 0)


def measure_mode(rig, firmware, row: BenchRow, samples: int, seed: int) -> ModeRate:
    """Run one work mode on a fresh virtual board until `samples` + 1 samples (SAMPLE or
    SAMPLE_POTS frames) arrived; RowRefused if the firmware refuses the row."""
    board = VirtualBoard(rig, firmware, seed=seed)
    try:
        decoder = StreamDecoder()
        decoder.feed(b"".join(board.advance(BOOT_US)))
        min_period = 100
        # every other leg out, the others in: the length controller has work to do
        offset_mm = setpoint_offset_mm(rig, SETPOINT_OFFSET_MM)
        lengths = board.plant.state.lengths_mm
        if offset_mm == 0.0:  # a hold: the lengths the pots read, which the controller regulates
            lengths = board.pots.reading_mm(lengths)
        targets = [min(a.max_length_mm, max(a.min_length_mm, length + offset_mm * (-1 if k % 2 else 1)))
                   for k, (a, length) in enumerate(zip(rig.actuators, lengths))]
        configure_seq = 1
        for seq, msg in enumerate((m.GetInfo(),
                                   m.Configure(period_us=min_period, sensor_mask=sensor_mask(rig, row),
                                               work_mode=row.mode, watchdog_ms=0),
                                   m.SetTargets(length_um=tuple(int(round(t * 1000)) for t in targets)),
                                   m.Start())):
            board.receive(encode_frame(msg, seq))
        t_us: list[int] = []
        overruns = 0
        kinds: set[str] = set()
        compute_us: list[int] = []
        window_start = None
        step_us = 20_000.0
        while len(t_us) < samples + 1:
            for frame in decoder.feed(b"".join(board.advance(board.now_us + step_us))):
                msg = frame.msg
                if isinstance(msg, m.Info) and msg.min_period_us != min_period:
                    raise RuntimeError(f"firmware min_period_us {msg.min_period_us}, expected {min_period}")
                if isinstance(msg, m.Nack) and msg.acked_seq == configure_seq:
                    raise RowRefused(row.label)
                if isinstance(msg, m.Onboard) and window_start is not None and len(compute_us) < samples:
                    compute_us.append(msg.compute_us)
                if is_sample(msg) and len(t_us) <= samples:
                    if window_start is None:
                        window_start = board.i2c_timing()
                    t_us.append(msg.t_us)
                    kinds.add(msg.NAME)
                    overruns += bool(msg.state & m.SampleState.OVERRUN)
            if not t_us and board.now_us > BOOT_US + 1e6:
                # a paper-profile image streams text lines, not frames
                raise FirmwareBenchError(f"--firmware {firmware}: no SAMPLE frame within 1 s of START in row "
                                         f"{row.label} (a paper-profile image? use --profile paper)")
        if len(kinds) != 1:
            raise RuntimeError(f"work mode {row.mode:#x}: mixed sample messages {sorted(kinds)}")
        window_end = board.i2c_timing()
        intervals = np.diff(np.asarray(t_us, dtype=np.int64)) & 0xFFFFFFFF
        mean_us = float(np.mean(intervals))
        # Every sample of a mode does the same bus traffic (one burst read per IMU), so the
        # extra time per sample is the extra time between the snapshots over the IMU-1 burst
        # reads between them; modes without IMUs have no bus traffic while streaming.
        reads = window_end.imu_reads[0] - window_start.imu_reads[0]
        extra_us = (window_end.extra_us - window_start.extra_us) / reads if reads else 0.0
        bus_us = (window_end.real_bus_us - window_start.real_bus_us) / reads if reads else 0.0
        return ModeRate(
            mode=row.label, work=row.work, samples=len(intervals),
            rate_hz=1e6 / mean_us, paper_rate_hz=row.paper_rate_hz,
            bus_corrected_rate_hz=1e6 / (mean_us + extra_us), i2c_extra_us_per_sample=extra_us,
            i2c_bus_us_per_sample=bus_us, i2c_limit_hz=1e6 / bus_us if bus_us > 0 else None,
            overruns_flagged=overruns, sample_message=kinds.pop(),
            onboard_compute_us=float(np.median(compute_us)) if compute_us else None,
        )
    finally:
        board.close()


def median_rates(runs: list[ModeRate]) -> ModeRate:
    first = runs[0]
    limits = [r.i2c_limit_hz for r in runs if r.i2c_limit_hz is not None]
    return ModeRate(
        mode=first.mode, work=first.work, samples=first.samples,
        rate_hz=statistics.median(r.rate_hz for r in runs), paper_rate_hz=first.paper_rate_hz,
        bus_corrected_rate_hz=statistics.median(r.bus_corrected_rate_hz for r in runs),
        i2c_extra_us_per_sample=statistics.median(r.i2c_extra_us_per_sample for r in runs),
        i2c_bus_us_per_sample=statistics.median(r.i2c_bus_us_per_sample for r in runs),
        i2c_limit_hz=statistics.median(limits) if limits else None,
        overruns_flagged=int(statistics.median(r.overruns_flagged for r in runs)),
        sample_message=first.sample_message,
        onboard_compute_us=statistics.median(r.onboard_compute_us for r in runs)
        if first.onboard_compute_us is not None else None,
    )


BUS_NOTE = ("simavr 1.6 ignores TWBR and clocks I2C bits at 1 µs; bus-corrected rates replace the "
            "simulated TWI waits by the same traffic at the firmware's 400 kHz (2.5 µs/bit, 9 bits/byte, "
            "1 bit per START/STOP); the I2C limit is 1 / that real bus time per sample")


def _image_rig_id(rig, firmware) -> str | None:
    """The rig id an image reports in INFO once booted (None without an INFO frame: a
    paper-profile image streams text)."""
    board = VirtualBoard(rig, firmware)
    try:
        decoder = StreamDecoder()
        decoder.feed(b"".join(board.advance(BOOT_US)))
        board.receive(encode_frame(m.GetInfo(), 0))
        for frame in decoder.feed(b"".join(board.advance(board.now_us + 20_000.0))):
            if isinstance(frame.msg, m.Info):
                return bytes(frame.msg.rig_id).rstrip(b"\0").decode("ascii", "replace")
        return None
    finally:
        board.close()


def _firmware(rig, rig_option: str, firmware_option: str | None):
    firmware = firmware_option or firmware_for_rig(rig)
    # a board that cannot start (no image, a plant the rig's kind cannot run yet) fails here,
    # before the progress bar, naming the option
    try:
        # without --firmware the board picks the rig's image itself, and its hint names the make target
        VirtualBoard(rig, firmware_option).close()
    except HilError as exc:
        option = f"--firmware {firmware_option}" if firmware_option and isinstance(exc, VirtualBoardError) else \
            f"--rig {rig_option}"
        raise FirmwareBenchError(f"{option}: {exc}") from None
    # an image built for another rig of the same counts would run and time another rig's work;
    # the rig's own image is always taken (every planar rig shares the committed planar image)
    if Path(firmware).resolve() == Path(firmware_for_rig(rig)).resolve():
        return firmware
    got = _image_rig_id(rig, firmware)
    want = rig.rig_id.encode("ascii", "replace")[:16].decode("ascii")  # INFO.rig_id is u8[16]
    if got is not None and got != want:
        option = f"--firmware {firmware_option}" if firmware_option else f"--rig {rig_option}"
        raise FirmwareBenchError(f"{option}: the image reports rig id {got!r}, not {want!r} (--rig {rig_option}); "
                                 f"build the rig's image (`make -C firmware_proto/firmware RIG=name`)")
    return firmware


def _fmt(value: float | None, digits: int = 2) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    if args.profile == "paper":
        return firmware_paper.run(args)
    rig = resolve_rig(args.rig)
    rows = select_rows(rig, args.modes, FirmwareBenchError)
    firmware = _firmware(rig, args.rig, args.firmware)
    console = Console(stderr=True)
    results: list[ModeRate] = []
    refused: list[BenchRow] = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[last]}"), console=console, transient=args.json) as progress:
        task = progress.add_task(f"Table 2 on the virtual board ({rig.rig_id})", total=len(rows) * args.repeats,
                                 last="")
        for row in rows:
            runs = []
            try:
                for r in range(args.repeats):
                    runs.append(measure_mode(rig, firmware, row, args.samples, seed=args.seed + r))
                    progress.update(task, advance=1,
                                    last=f"row {row.label}: {runs[-1].rate_hz:.1f} Hz "
                                         f"({runs[-1].bus_corrected_rate_hz:.1f} Hz bus-corrected)")
            except RowRefused:
                refused.append(row)
                progress.update(task, advance=args.repeats - len(runs), last=f"row {row.label}: refused")
                continue
            results.append(median_rates(runs))
    targets = targets_for_rig(rig)
    verdicts = []
    for target in targets:
        got = next((r for r in results if r.mode == target.label), None)
        if got is not None:
            verdicts.append((target, got.bus_corrected_rate_hz, got.bus_corrected_rate_hz >= target.min_hz))
    if args.json:
        print(json.dumps({
            "rig": rig.rig_id, "firmware": str(firmware), "samples": args.samples, "repeats": args.repeats,
            "note": BUS_NOTE, "modes": [asdict(r) for r in results],
            "refused": [{"mode": r.label, "work": r.work} for r in refused],
            "targets": [{"mode": t.label, "min_hz": t.min_hz, "what": t.what, "bus_corrected_rate_hz": v, "met": ok}
                        for t, v, ok in verdicts],
        }, indent=2))
        return 0
    out = Console()
    out.print(_table(Table, rig, results, args))
    out.print(f"note: {BUS_NOTE}")
    if refused:
        out.print(f"refused by the firmware for {rig.rig_id} (no on-board estimators for this rig): rows "
                  f"{', '.join(r.label for r in refused)}")
    for target, value, ok in verdicts:
        out.print(f"{target.what}: {value:.1f} Hz bus-corrected; target {target.min_hz:.0f} Hz "
                  f"{'met' if ok else 'NOT met'}")
    return 0


def _table(Table, rig, results: list[ModeRate], args):
    paper = any(r.paper_rate_hz is not None for r in results)
    table = Table(title=f"Table 2 on the virtual board: {rig.rig_id}, {len(rig.imus)} IMUs, {len(rig.actuators)} "
                        f"actuators ({args.samples} samples, median of {args.repeats} seeds)")
    columns = ["row", "included work", "frame", "on-board µs", "rate Hz"] + (["paper Hz", "×paper"] if paper else []) + \
        ["bus-corr. Hz"] + (["×paper"] if paper else []) + ["I²C limit Hz"] + (["≥4×"] if paper else [])
    for col in columns:
        table.add_column(col, justify="left" if col == "included work" else "right")
    for r in results:
        cells = [r.mode, r.work, r.sample_message, _fmt(r.onboard_compute_us, 0), f"{r.rate_hz:.2f}"]
        if paper:
            ok = min(r.rate_hz, r.bus_corrected_rate_hz) >= TARGET_FACTOR * r.paper_rate_hz
            cells += [f"{r.paper_rate_hz:.2f}", f"{r.rate_hz / r.paper_rate_hz:.2f}", f"{r.bus_corrected_rate_hz:.2f}",
                      f"{r.bus_corrected_rate_hz / r.paper_rate_hz:.2f}", _fmt(r.i2c_limit_hz, 1), "yes" if ok else "no"]
        else:
            cells += [f"{r.bus_corrected_rate_hz:.2f}", _fmt(r.i2c_limit_hz, 1)]
        table.add_row(*cells)
    return table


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
    parser.add_argument("--firmware", help="firmware .elf (default: the image built for the rig and profile, "
                                           "firmware_proto/firmware/build/[RIG/][paper/]firmware.elf)")
    parser.add_argument("--profile", choices=("fast", "paper"), default="fast",
                        help="fast (default): the binary protocol at 1 Mbaud, 400 kHz I2C; paper: the firmware built "
                             "as the paper's sketch ran (100 kHz I2C, Table 2's displayed data as text at 115200 baud, "
                             "NR with exactly 3 iterations, float math; hil.perf.firmware_paper)")
    parser.set_defaults(func=run)
