"""A spatial rig is measured by the camera only through its platform [[markers]]: without them
optical truth is refused in one line that says what the rig file lacks."""

import re
from pathlib import Path
from types import SimpleNamespace

import pytest

from hil.core.rig import loads_rig
from hil.host.recorded import ReplayError
from hil.host.truth import optical_truth, optical_truth_measures

RIGS = Path(__file__).resolve().parents[2] / "rigs"


def _without_markers(name):
    text = (RIGS / f"{name}.toml").read_text(encoding="utf-8")
    kept = re.sub(r"\[\[markers\]\]\nname = [^\n]*\nbody = [^\n]*\nposition_body_mm = [^\n]*\n", "", text)
    assert kept != text
    return loads_rig(kept)


@pytest.mark.parametrize("name", ["rps3_bench", "rrs3_bench", "stewart_6ups_bench"])
def test_a_spatial_rig_is_measured_through_its_markers_and_refused_without_them(name):
    assert optical_truth_measures(loads_rig((RIGS / f"{name}.toml").read_text(encoding="utf-8")))
    rig = _without_markers(name)
    assert not optical_truth_measures(rig)
    with pytest.raises(ReplayError) as info:
        optical_truth(SimpleNamespace(path="s.mcap"), rig, None)
    assert str(info.value) == (
        f"s.mcap: optical ground truth of a {rig.mechanism.kind} rig (x_mm, y_mm, z_mm, roll_deg, pitch_deg, yaw_deg) "
        f"needs [[markers]] on its platform in the rig file (at least 4, for PnP), and rig {rig.rig_id} has none: "
        "add them, or use --truth simulation")
