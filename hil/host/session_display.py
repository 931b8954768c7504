"""What a running session shows: the live panel (rich) and the summary table at its end.

Both read a `hil.host.session.SessionRunner` / `SessionStats` and draw nothing else; the session
runs the same without them (`progress=False`)."""

from __future__ import annotations

import time


class LiveDisplay:
    """rich live panel: elapsed device time, samples, achieved rate, loss and CRC counters."""

    def __init__(self, runner):  # a hil.host.session.SessionRunner
        from rich.console import Console
        from rich.live import Live

        self.runner = runner
        self._console = Console(stderr=True)
        self._live = Live(self._render(), console=self._console, refresh_per_second=8, transient=False)
        self._last = 0.0

    def _render(self):
        from rich.progress_bar import ProgressBar
        from rich.table import Table

        r = self.runner
        st = r.stats
        dec = r.client.counters.decoder if r.client else {}
        link = r.client.counters if r.client else None
        total = r.config.trajectory.duration_s
        elapsed_us = r.frames.elapsed_us if r.frames is not None else None
        done = 0.0 if elapsed_us is None else elapsed_us * 1e-6
        table = Table.grid(padding=(0, 2))
        table.add_row(ProgressBar(total=total, completed=min(done, total), width=40),
                      f"{done:6.2f} / {total:.2f} s device time")
        table.add_row("samples", f"{st.samples}   rate {st.achieved_rate_hz:8.2f} Hz   wall {st.wall_s:6.2f} s")
        table.add_row("loss", f"frames lost {link.frames_lost if link else 0}   CRC {dec.get('crc', 0)}   "
                              f"COBS {dec.get('cobs', 0)}   length {dec.get('length', 0)}   "
                              f"overruns {st.overruns_flagged}   reboots {st.reboots}")
        return table

    def start(self) -> None:
        self._live.start()

    def update(self) -> None:
        now = time.monotonic()
        if now - self._last >= 0.1:
            self._last = now
            self._live.update(self._render())

    def stop(self) -> None:
        self._live.update(self._render())
        self._live.stop()


def summary_table(stats):
    from rich.table import Table

    table = Table(title=f"session {stats.out}" if stats.out else "session", show_header=True)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for name, value in stats.rows():
        table.add_row(name, value)
    return table
