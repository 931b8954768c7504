"""Live view: a Foxglove WebSocket server (the `foxglove-sdk` package) fed from the recorder.

`LiveServer.offer(topic, data, log_time_ns, publish_time_ns)` is what `Recorder.add_listener`
calls after each recorded message. It never blocks and never raises: it appends to a bounded
queue (the oldest message is dropped and counted when it is full) and a publisher thread hands
the queue to the SDK, whose own per-viewer outbox is bounded too (`viewer_backlog`). A slow or
absent viewer therefore costs live messages, never recorded ones.

Topics and schemas are the recording's (`hil.host.recording.TOPIC_SCHEMAS`, via `schema_of_topic` and
`schema_data`), so one Foxglove layout serves a live session and its recording. The raw wire
topics are not served (base64 of every byte doubles the traffic and no panel plots them), and
camera frames are decimated to `image_rate_hz`.

The SDK does not expose how many messages its per-viewer outbox dropped; it logs once when a
viewer's outbox fills. Those episodes are counted as `viewer_overflows` (and the log lines kept
off the terminal), beside the exact count of the queue's own drops.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import socket
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from hil.errors import HilError
from hil.host.recording import SCHEMA_OF_TOPIC, schema_data, schema_of_topic

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_ADDRESS = f"{DEFAULT_HOST}:{DEFAULT_PORT}"
NOT_SERVED = frozenset({"/wire/rx", "/wire/tx"})
IMAGE_TOPIC = "/camera/image"
# ~10 s of a 500 Hz session's per-sample topics would be 60k; 16k messages (a few MB) is ~3 s of
# it, enough to ride out a scheduling hiccup and small enough to keep the memory bounded.
QUEUE_SIZE = 16384
VIEWER_BACKLOG = 4096  # the SDK's per-viewer outbox, in messages
DEFAULT_IMAGE_RATE_HZ = 5.0
SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk >= 0.30 speaks: foxglove.websocket.v1's successor


class LiveError(HilError):
    """The live view cannot start; the message names the --live address."""


def parse_address(text: str) -> tuple[str, int]:
    """HOST:PORT (PORT 0 picks a free port). Raises ValueError with a user-facing reason."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        raise ValueError(f"must be HOST:PORT (e.g. {DEFAULT_ADDRESS}), got {text!r}")
    host = host.strip("[]") or DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"must be HOST:PORT with an integer port in [0, 65535], got {text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"must be HOST:PORT with an integer port in [0, 65535], got {text!r}")
    return host, port


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_port_free(host: str, port: int) -> None:
    """Bind once before the session starts, so a port in use is a one-line error, not a failed
    server in the middle of a session."""
    where = f"--live {host}:{port}"
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise LiveError(f"{where}: unknown host ({exc.strerror})") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            sock.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise LiveError(f"{where}: the port is already in use; give another --live HOST:PORT") from None
            raise LiveError(f"{where}: cannot listen there: {exc.strerror or exc}") from None


@dataclass
class LiveStats:
    offered: int = 0  # messages the recorder offered (wire topics excluded)
    published: int = 0  # handed to the WebSocket server
    dropped: int = 0  # dropped by the live queue (full): the exact count
    decimated: int = 0  # camera frames skipped by the image rate
    viewer_overflows: int = 0  # times a viewer's outbox in the SDK filled (it then drops oldest)
    ignored_client_messages: int = 0  # garbage or unknown ops a viewer sent (the SDK ignores them)
    max_queue: int = 0
    clients: set = field(default_factory=set)

    def rows(self) -> list[tuple[str, str]]:
        return [
            ("live messages sent", f"{self.published} of {self.offered}"),
            ("live messages dropped", f"{self.dropped} (queue full)"
             + (f", viewer outbox overflowed {self.viewer_overflows}x" if self.viewer_overflows else "")),
            ("live camera frames skipped", f"{self.decimated} (image rate)"),
            ("live viewers", f"{len(self.clients)}"),
        ]

    def as_dict(self) -> dict[str, Any]:
        return {"offered": self.offered, "published": self.published, "dropped": self.dropped,
                "decimated": self.decimated, "viewer_overflows": self.viewer_overflows,
                "ignored_client_messages": self.ignored_client_messages, "max_queue": self.max_queue,
                "viewers": len(self.clients)}


class _SdkLog(logging.Handler):
    """Counts what the SDK reports through Python logging instead of printing it over the
    session's live panel."""

    def __init__(self, stats: LiveStats):
        super().__init__(logging.INFO)
        self._stats = stats

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if "outbox for client" in text and "full" in text:
            self._stats.viewer_overflows += 1
        elif text.startswith("Invalid message from"):
            self._stats.ignored_client_messages += 1


class _Listener:
    def __init__(self, stats: LiveStats):
        self._stats = stats

    def on_subscribe(self, client, channel) -> None:
        self._stats.clients.add(client.id)

    def on_unsubscribe(self, client, channel) -> None:
        pass


class LiveServer:
    """The live view of one session (or replay). Usage::

        live = LiveServer("127.0.0.1", 8765).start()   # LiveError: port in use, no SDK
        recorder.add_listener(live.offer)
        ...
        live.close()
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, queue_size: int = QUEUE_SIZE,
                 image_rate_hz: float = DEFAULT_IMAGE_RATE_HZ, viewer_backlog: int = VIEWER_BACKLOG,
                 name: str = "parallel-hil"):
        self.host, self.port = host, port
        self.stats = LiveStats()
        self._queue: deque = deque()
        self._queue_size = queue_size
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._image_period_ns = int(1e9 / image_rate_hz) if image_rate_hz > 0 else None
        self._last_image_ns: int | None = None
        self._viewer_backlog = viewer_backlog
        self._name = name
        self._server = None
        self._context = None
        self._channels: dict[str, Any] = {}
        self._channel_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._log_handler: _SdkLog | None = None

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def start(self) -> LiveServer:
        try:
            import foxglove
        except ImportError:
            raise LiveError("--live needs the optional foxglove-sdk package: "
                            "pip install 'parallel-hil[live]'") from None
        check_port_free(self.host, self.port)
        self._log_handler = _SdkLog(self.stats)
        sdk_log = logging.getLogger("foxglove")
        sdk_log.addHandler(self._log_handler)
        sdk_log.setLevel(logging.INFO)
        sdk_log.propagate = False
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=self._name, host=self.host, port=self.port, context=self._context,
                server_listener=_Listener(self.stats), message_backlog_size=self._viewer_backlog)
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types for a failed bind
            self._detach_log()
            raise LiveError(f"--live {self.host}:{self.port}: the live server did not start: {exc}") from None
        self.port = self._server.port
        # advertised before the first sample, so a viewer subscribed at start-up misses none
        self.advertise(t for t in SCHEMA_OF_TOPIC if t not in NOT_SERVED)
        self._thread = threading.Thread(target=self._publish_loop, name="hil-live", daemon=True)
        self._thread.start()
        return self

    def advertise(self, topics) -> None:
        """Create the channels of these topics now (a rig's /imu/NAME and /actuator/NAME)."""
        for topic in topics:
            self._channel(topic)

    def advertise_schema(self, topic: str, schema_name: str, data: bytes) -> None:
        """A channel with a schema of its own (the replay overlay's, read from its file)."""
        if topic in self._channels:
            return
        import foxglove

        with self._channel_lock:
            if topic not in self._channels:
                self._channels[topic] = foxglove.Channel(
                    topic, schema=foxglove.Schema(name=schema_name, encoding="jsonschema", data=data),
                    message_encoding="json", context=self._context)

    def warning(self) -> str | None:
        """The warning for an address other machines can reach (there is no authentication)."""
        if is_loopback(self.host):
            return None
        return (f"hil: warning: --live {self.host}:{self.port} serves the session to every machine "
                "that can reach this one, without authentication")

    # --- the recorder side: never blocks -------------------------------------------------

    def offer(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        if topic in NOT_SERVED:
            return
        st = self.stats
        if topic == IMAGE_TOPIC and self._image_period_ns is not None:
            if self._last_image_ns is not None and log_time_ns - self._last_image_ns < self._image_period_ns:
                st.decimated += 1
                return
            self._last_image_ns = log_time_ns
        with self._lock:
            st.offered += 1
            if len(self._queue) >= self._queue_size:
                self._queue.popleft()  # the oldest: a live view wants the newest
                st.dropped += 1
            self._queue.append((topic, data, log_time_ns))
            if len(self._queue) > st.max_queue:
                st.max_queue = len(self._queue)
        self._wake.set()

    # --- the publisher thread ------------------------------------------------------------

    def _channel(self, topic: str):
        channel = self._channels.get(topic)
        if channel is not None:
            return channel
        with self._channel_lock:  # advertise() (the caller's thread) and the publisher
            channel = self._channels.get(topic)
            if channel is not None:
                return channel
            import foxglove

            name = schema_of_topic(topic)
            schema = None if name is None else foxglove.Schema(
                name=name, encoding="jsonschema", data=schema_data(name))
            channel = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self._context)
            self._channels[topic] = channel
        return channel

    def _publish_loop(self) -> None:
        while True:
            self._wake.wait(0.1)
            self._wake.clear()
            with self._lock:
                batch, self._queue = self._queue, deque()
            for topic, data, log_time_ns in batch:
                self._channel(topic).log(data, log_time=log_time_ns)
            self.stats.published += len(batch)
            if self._stop.is_set() and not self._queue:
                return

    def drain(self, timeout_s: float = 2.0) -> None:
        """Wait until the publisher has handed every queued message to the server."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if not self._queue and self.stats.published + self.stats.dropped >= self.stats.offered:
                    return
            time.sleep(0.005)

    def close(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._wake.set()
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._server is not None:
            self._server.stop()
            self._server = None
        self._detach_log()

    def _detach_log(self) -> None:
        if self._log_handler is not None:
            logging.getLogger("foxglove").removeHandler(self._log_handler)
            self._log_handler = None

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def print_warning(live: LiveServer) -> None:
    text = live.warning()
    if text:
        print(text, file=sys.stderr)
