"""`hil recover FILE.mcap.part`: salvage an interrupted recording."""

from __future__ import annotations

from hil.recording import recover


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "recover", help="salvage an interrupted recording (FILE.mcap.part) up to its last complete chunk",
    )
    parser.add_argument("part", help="the interrupted recording, e.g. session.mcap.part")
    parser.add_argument("--out", help="output file (default: the name without .part)")
    parser.set_defaults(func=main)


def main(args) -> int:
    from pathlib import Path

    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TransferSpeedColumn

    total = Path(args.part).stat().st_size if Path(args.part).is_file() else 0
    with Progress(TextColumn("salvaging"), BarColumn(), DownloadColumn(), TransferSpeedColumn(),
                  TextColumn("{task.fields[messages]} messages"), console=Console(stderr=True),
                  transient=True) as bar:
        task = bar.add_task("recover", total=total, messages=0)
        report = recover(args.part, args.out,
                         progress=lambda done, n: bar.update(task, completed=done, messages=n))
    print(f"recovered {report.output}: {report.messages} messages in {len(report.topics)} topics "
          f"from {report.chunks} complete chunks, {report.metadata} metadata records")
    print(f"  salvaged {report.bytes_salvaged} of {report.bytes_total} bytes; stopped at: {report.stopped_by}")
    for topic, count in sorted(report.topics.items()):
        print(f"  {topic:<20} {count}")
    return 0
