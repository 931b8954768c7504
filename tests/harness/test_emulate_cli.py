"""`hil emulate` serves the emulator on a pty reached through its symlink, like a serial port."""

import signal
import subprocess
import sys
import time

import pytest

from hil.host.device import DeviceClient, DeviceError, info_rig_id


def test_hil_emulate_link_is_a_serial_port_for_the_client(tmp_path):
    link = tmp_path / "ttyHIL"
    proc = subprocess.Popen([sys.executable, "-m", "hil", "emulate", "--rig", "planar_3rpr_paper", "--link", str(link)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        assert first.startswith("hil emulate: rig 3rpr-paper on /dev/pts/") and str(link) in first
        assert link.is_symlink()
        client = DeviceClient(str(link))
        info = client.open()
        assert info_rig_id(info) == "3rpr-paper" and info.device_kind == 1
        with pytest.raises(DeviceError, match="refused CONFIGURE .*bad value"):
            client.configure(period_us=10)
        client.configure(period_us=5000)
        assert client.status().samples_sent == 0
        client.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "stopped" in out
    t0 = time.monotonic()
    while link.is_symlink() and time.monotonic() - t0 < 2:
        time.sleep(0.05)
    assert not link.exists()
