"""`hil recover FILE.mcap.part`: salvage an interrupted or damaged recording."""

from __future__ import annotations

from pathlib import Path

from hil.host.recovery import plan_output, recover


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "recover", help="salvage an interrupted or damaged recording, keeping every intact chunk",
        description="Read FILE record by record, skip damaged chunks and keep everything else, into a new "
                    "file (never over an existing one). Exit code 0: nothing was lost; 1: some time ranges "
                    "were lost (listed).",
    )
    parser.add_argument("part", type=Path, help="the recording, e.g. session.mcap.part")
    parser.add_argument("--out", type=Path,
                        help="output file, which must not exist (default: the name without .part, "
                             "or NAME.recovered.mcap when that exists)")
    parser.set_defaults(func=main)


def _span(report, t_ns: int | None, edge: str) -> str:
    if t_ns is None:
        return edge
    if report.first_log_time_ns is None:
        return f"{t_ns * 1e-9:.6f} s"
    return f"{(t_ns - report.first_log_time_ns) * 1e-9:+.3f} s"


def main(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TransferSpeedColumn

    out = plan_output(args.part, args.out)  # refusals come before the progress display
    total = args.part.stat().st_size
    with Progress(TextColumn("salvaging"), BarColumn(), DownloadColumn(), TransferSpeedColumn(),
                  TextColumn("{task.fields[records]} records"), console=Console(stderr=True),
                  transient=True) as bar:
        task = bar.add_task("recover", total=total, records=0)
        report = recover(args.part, out,
                         progress=lambda done, n: bar.update(task, completed=done, records=n))
    print(f"recovered {report.output}: {report.messages} messages in {len(report.topics)} topics "
          f"from {report.chunks} intact chunks, {report.metadata} metadata records, "
          f"{report.attachments} attachments")
    print(f"  read {report.bytes_salvaged} of {report.bytes_total} bytes; stopped at: {report.stopped_by}")
    for topic, count in sorted(report.topics.items()):
        print(f"  {topic:<20} {count}")
    for lost in report.lost:
        how = "the chunk's own time range" if lost.from_header else "between the intact neighbours"
        print(f"  LOST bytes {lost.offset}..{lost.resumed_at}: {lost.reason}; log time "
              f"{_span(report, lost.start_ns, 'start')} .. {_span(report, lost.end_ns, 'end')} "
              f"from the first message ({how})")
    if report.orphaned_messages:
        print(f"  LOST {report.orphaned_messages} messages whose channel record was in a damaged chunk")
    return 1 if report.lost_anything else 0
