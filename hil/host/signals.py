"""Stopping a session on a signal: Ctrl-C, SIGTERM and SIGHUP (the terminal went away) only set
a flag, from the very start to the end of the shutdown, and the session stops at its next check
(between start-up steps, or in the streaming loop). So no exception ever lands in the middle of
writing a record, and the recording is finished and renamed as after a normal end."""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}


class StopRequested(Exception):
    """Raised by `StopSignals.check` once a stop signal arrived; args[0] is the signal number."""


def signal_name(signum: int) -> str:
    return STOP_SIGNALS.get(signum, str(signum))


class StopSignals:
    """While entered (in the main thread: Python delivers signals there only), the stop signals
    record which one arrived; leaving restores the previous handlers."""

    def __init__(self):
        self.received: int | None = None
        self._previous: dict = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def _on_signal(self, signum, frame) -> None:
        self.received = signum

    def check(self) -> None:
        if self.received is not None:
            raise StopRequested(self.received)
