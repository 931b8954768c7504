"""A Foxglove WebSocket viewer written from the protocol's description, for the live-view tests.

It uses the `websockets` package, not the SDK, so the tests check the server against an
independent reading of the protocol: JSON `serverInfo` and `advertise` text frames, a JSON
`subscribe`, then binary message-data frames, opcode 0x01, u32 subscription id, u64 log time
(little-endian) and the payload.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

import websockets.sync.client as ws_client

# foxglove-sdk 0.30 speaks foxglove.sdk.v1, the successor of foxglove.websocket.v1 (same frames);
# a viewer offers both, as the Foxglove app does.
SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
OP_MESSAGE_DATA = 0x01


@dataclass
class Received:
    topic: str
    subscription: int
    channel_id: int
    log_time_ns: int
    payload: bytes
    received_ns: int


@dataclass
class Viewer:
    url: str
    rcvbuf: int | None = None  # a small receive buffer makes a stalled viewer fill the server's outbox fast
    server_info: dict | None = None
    channels: dict[int, dict] = field(default_factory=dict)  # channel id -> advertised channel
    subscriptions: dict[int, int] = field(default_factory=dict)  # subscription id -> channel id
    messages: list[Received] = field(default_factory=list)
    text_frames: list[dict] = field(default_factory=list)
    bad_frames: list[bytes] = field(default_factory=list)
    subprotocol: str | None = None
    closed: bool = False

    def connect(self, timeout_s: float = 10.0) -> Viewer:
        host, port = self.url.removeprefix("ws://").rsplit(":", 1)
        deadline = time.monotonic() + timeout_s
        while True:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            if self.rcvbuf:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.rcvbuf)
            try:
                sock.connect((host, int(port)))
                break
            except OSError:
                sock.close()
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)
        self._ws = ws_client.connect(self.url, sock=sock, subprotocols=SUBPROTOCOLS, compression=None,
                                     max_size=None, open_timeout=timeout_s)
        self.subprotocol = self._ws.subprotocol
        self.server_info = json.loads(self._ws.recv(timeout=timeout_s))
        return self

    def _on_text(self, frame: str) -> list[dict]:
        msg = json.loads(frame)
        self.text_frames.append(msg)
        new = []
        if msg.get("op") == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["id"]] = ch
                new.append(ch)
        return new

    def _subscribe(self, channels: list[dict]) -> None:
        subs = []
        for ch in channels:
            sub_id = len(self.subscriptions) + 100  # not the channel id, so a mix-up shows
            self.subscriptions[sub_id] = ch["id"]
            subs.append({"id": sub_id, "channelId": ch["id"]})
        if subs:
            self._ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def subscribe_advertised(self, settle_s: float = 0.3) -> None:
        """Read the advertisements the server sends at connection and subscribe to every channel."""
        deadline = time.monotonic() + settle_s
        while time.monotonic() < deadline:
            try:
                frame = self._ws.recv(timeout=max(0.01, deadline - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                self._subscribe(self._on_text(frame))
            else:
                self._on_binary(frame)

    def _on_binary(self, frame: bytes) -> None:
        now = time.time_ns()
        if len(frame) < 13 or frame[0] != OP_MESSAGE_DATA:
            self.bad_frames.append(frame)
            return
        sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
        channel_id = self.subscriptions.get(sub_id, -1)
        topic = self.channels.get(channel_id, {}).get("topic", "?")
        self.messages.append(Received(topic, sub_id, channel_id, log_ns, frame[13:], now))

    def send_raw(self, data) -> None:
        self._ws.send(data)

    def read_until(self, stop: threading.Event, idle_s: float = 1.0) -> None:
        """Read (subscribing to late advertisements) until `stop` is set and the stream is idle."""
        while True:
            try:
                frame = self._ws.recv(timeout=0.1)
            except TimeoutError:
                if stop.is_set():
                    idle_deadline = getattr(self, "_idle", None) or time.monotonic() + idle_s
                    self._idle = idle_deadline
                    if time.monotonic() > idle_deadline:
                        return
                continue
            except Exception:  # noqa: BLE001 - the server closed the connection
                self.closed = True
                return
            self._idle = None
            if isinstance(frame, str):
                self._subscribe(self._on_text(frame))
            else:
                self._on_binary(frame)

    def close(self) -> None:
        try:
            self._ws.close()
        except Exception:  # noqa: BLE001 - already closed by the server
            pass
