"""A Foxglove WebSocket viewer in a process of its own, for `hil bench live`.

    python -m hil.perf._live_viewer URL RESULT.json [--stall-s S] [--for-s S]

Connects (retrying until the server is up), subscribes to every advertised channel, optionally
stops reading for `--stall-s`, then reads until the stream has been idle for 1 s (or `--for-s`
is over) and writes, per topic, the count of messages and, for /device/sample, the latency from
the frame's log time (the session's receipt of the sample, time.time_ns on this machine) to
this process receiving it (the same clock).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from collections import Counter


def main(argv=None) -> int:
    import websockets.sync.client as ws_client

    p = argparse.ArgumentParser()
    p.add_argument("url")
    p.add_argument("out")
    p.add_argument("--stall-s", type=float, default=0.0)
    p.add_argument("--for-s", type=float, default=600.0)
    args = p.parse_args(argv)
    deadline = time.monotonic() + 30
    while True:
        try:
            ws = ws_client.connect(args.url, subprotocols=["foxglove.websocket.v1", "foxglove.sdk.v1"],
                                   compression=None, max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.02)
    channels: dict[int, str] = {}
    subs: dict[int, str] = {}
    counts: Counter = Counter()
    latency_ms: list[float] = []
    first = True
    idle_since = None
    end = time.monotonic() + args.for_s
    while time.monotonic() < end:
        try:
            frame = ws.recv(timeout=0.1)
        except TimeoutError:
            if counts and idle_since is None:
                idle_since = time.monotonic()
            if idle_since is not None and time.monotonic() - idle_since > 1.0:
                break
            continue
        except Exception:  # noqa: BLE001 - the server closed the connection
            break
        idle_since = None
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg.get("op") == "advertise":
                new = []
                for ch in msg["channels"]:
                    channels[ch["id"]] = ch["topic"]
                    sub_id = len(subs) + 1
                    subs[sub_id] = ch["topic"]
                    new.append({"id": sub_id, "channelId": ch["id"]})
                ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                if first and args.stall_s > 0:
                    first = False
                    print("stalled", file=sys.stderr, flush=True)
                    time.sleep(args.stall_s)  # the socket is not read: the server's outbox fills
            continue
        now = time.time_ns()
        if frame[0] != 0x01:
            continue
        sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
        topic = subs.get(sub_id, "?")
        counts[topic] += 1
        if topic == "/device/sample":
            latency_ms.append((now - log_ns) * 1e-6)
    ws.close()
    with open(args.out, "w") as f:
        json.dump({"counts": counts, "sample_latency_ms": latency_ms}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
