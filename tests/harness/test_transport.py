"""The serial transport reads what is waiting in blocks on every kind of port, socket:// included."""

import base64
import os
import socket
import threading

import numpy as np
import pytest

from hil.host.recording import Recorder
from hil.host.transport import READ_BLOCK, Transport, TransportError
from tests.mcap_topics import read_topics

N_BYTES = 256 * 1024
WRITE_BYTES = 2048  # the server writes in pieces, as a device streams


def _serve(listener: socket.socket, data: bytes, done: threading.Event) -> None:
    conn, _ = listener.accept()
    with conn:
        conn.recv(1)  # the host's request: pyserial discards what is waiting when it opens a socket
        for i in range(0, len(data), WRITE_BYTES):
            conn.sendall(data[i: i + WRITE_BYTES])
        done.wait(30)  # keep the connection until the client has read everything


def test_socket_url_is_read_in_blocks_and_recorded_byte_for_byte(tmp_path):
    data = np.random.default_rng(3).integers(0, 256, N_BYTES, dtype=np.uint8).tobytes()
    listener = socket.create_server(("127.0.0.1", 0))
    done = threading.Event()
    server = threading.Thread(target=_serve, args=(listener, data, done), daemon=True)
    server.start()
    out = tmp_path / "wire.mcap"
    transport = Transport(f"socket://127.0.0.1:{listener.getsockname()[1]}")
    transport.write(b"\x00")
    try:
        with Recorder(out) as rec:
            received = 0
            while received < N_BYTES:
                chunk = transport.read()
                if chunk:
                    rec.write_wire("/wire/rx", chunk, 0)
                    received += len(chunk)
    finally:
        done.set()
        transport.close()
        server.join(5)
        listener.close()
    chunks = [base64.b64decode(m["data_b64"]) for m in read_topics(out)["/wire/rx"]]
    assert b"".join(chunks) == data
    # at most one read per piece the server wrote (reads take everything waiting), never a byte each
    assert len(chunks) <= N_BYTES // WRITE_BYTES
    assert max(len(c) for c in chunks) <= READ_BLOCK


def test_socket_peer_closing_is_a_lost_link(tmp_path):
    listener = socket.create_server(("127.0.0.1", 0))
    transport = Transport(f"socket://127.0.0.1:{listener.getsockname()[1]}")
    conn, _ = listener.accept()
    transport.write(b"\x00")
    conn.recv(1)
    conn.sendall(b"\x01\x02\x03")
    conn.close()
    listener.close()
    try:
        got = b""
        with pytest.raises(TransportError, match="link lost after 3 bytes read"):
            while True:
                got += transport.read()
        assert got == b"\x01\x02\x03"
    finally:
        transport.close()


def test_a_pty_is_still_read_in_blocks():
    master, slave = os.openpty()
    transport = Transport(os.ttyname(slave))
    try:
        os.write(master, bytes(range(200)))
        got = b""
        while len(got) < 200:
            got += transport.read()
        assert got == bytes(range(200)) and transport.reads <= 2
    finally:
        transport.close()
        os.close(master)
        os.close(slave)
