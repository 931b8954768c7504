"""DeviceClient lifecycle: closing while the heartbeat runs, and sending on a closed client."""

import threading
import time

import pytest

from firmware_proto import messages as m
from hil.host.device import DeviceClient, DeviceError
from hil.devices.emulator.device import EmulatedDevice
from hil.devices.emulator.pty import PtyLink
from hil.core.rig import resolve_rig


@pytest.fixture(scope="module")
def rig():
    return resolve_rig("planar_3rpr_paper")


@pytest.fixture
def thread_exceptions(monkeypatch):
    caught = []
    monkeypatch.setattr(threading, "excepthook", lambda args: caught.append(args))
    return caught


def test_close_while_the_heartbeat_sends_raises_nothing_in_any_thread(rig, thread_exceptions):
    # A heartbeat period far below the write time keeps the heartbeat thread inside send(),
    # often waiting for room in a full pty buffer, so close() meets it mid-write in many cycles.
    heartbeats = 0
    with PtyLink(EmulatedDevice(rig)) as link:
        for cycle in range(40):
            client = DeviceClient(link.path, heartbeat_s=0.0001)
            client.open()
            client.start_heartbeat()
            time.sleep(0.001 * (cycle % 3))
            client.close()
            heartbeats += client.counters.heartbeats
            assert not client._heartbeat.is_alive() and not client._reader.is_alive()
    assert heartbeats > 40  # the heartbeat really was sending while the clients closed
    assert [f"{a.thread.name}: {a.exc_type.__name__}: {a.exc_value}" for a in thread_exceptions] == []


def test_send_on_a_closed_client_raises_the_clients_own_error(rig, thread_exceptions):
    with PtyLink(EmulatedDevice(rig)) as link:
        client = DeviceClient(link.path, heartbeat_s=0.01)
        client.open()
        client.start_heartbeat()
        client.close()
        with pytest.raises(DeviceError, match="closed"):
            client.send(m.Ping(host_time_us=1))
        with pytest.raises(DeviceError, match="closed"):
            client.ping()
        client.close()  # closing twice is harmless
    assert thread_exceptions == []
