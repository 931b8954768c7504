"""/sim/dynamics as the session writes it (hil.host.session_topics): json.dumps of the
SIM_DYNAMICS values keyed as hil.SimDynamics says, a non-finite effort as null, and the bytes
the recording's reader accepts (hil.host.mcap_json)."""

import json
import math

import jsonschema
import pytest

from firmware_proto import messages as m
from hil.core.rig import resolve_rig
from hil.host.mcap_json import TOPIC_KEYS
from hil.host.recording import TOPIC_SCHEMAS
from hil.host.session_topics import SessionTopics


@pytest.mark.parametrize("rig_name", ["rps3_bench", "rrs3_bench", "stewart_6ups_bench"])
def test_sim_dynamics_is_json_dumps_of_the_message_values(rig_name):
    rig = resolve_rig(rig_name)
    n = len(rig.actuators)
    needed = [1.5 * k - 4.0 for k in range(n)]
    needed[-1] = math.inf  # no JSON form: null, as every recorded number
    got = [min(max(v, -3.0), 3.0) for v in needed[:-1]] + [math.nan]
    # the values as they come off the wire: f32-rounded floats in tuples
    msg = m.SimDynamics.decode_payload(m.SimDynamics(t_us=7, force_needed=tuple(needed), force_got=tuple(got),
                                                     saturated=0b101).encode_payload())
    data = SessionTopics(rig).sim_dynamics(9, msg.force_needed, msg.force_got, msg.saturated)
    doc = {"t_us": 9, "force_needed": [*msg.force_needed[:-1], None], "force_got": [*msg.force_got[:-1], None],
           "saturated": 5}
    assert data == json.dumps(doc, separators=(",", ":")).encode()
    parsed = json.loads(data)
    jsonschema.Draft202012Validator(TOPIC_SCHEMAS["hil.SimDynamics"][0]).validate(parsed)
    assert all(ok(parsed[key]) for key, (ok, _what) in TOPIC_KEYS["/sim/dynamics"].items())
