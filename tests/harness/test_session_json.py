"""The session's hand-formatted per-sample JSON is what json.dumps would write, and valid."""

import json

import jsonschema
from mcap.reader import make_reader

from hil.host.recording import TOPIC_SCHEMAS, schema_of_topic
from hil.host.session_topics import json_number as _json_number


def test_json_number_matches_json_dumps():
    for v in (0.0, -1.5, 1e-300, 123456.789, 9.80665 * 3, 1 / 3, None):
        assert _json_number(v) == json.dumps(v)


def test_recorded_session_messages_parse_and_follow_their_schemas(bench):
    stats = bench.run_session("sine", duration_s=0.5, rate_hz=200.0)
    seen = set()
    validators = {name: jsonschema.Draft202012Validator(schema) for name, (schema, _) in TOPIC_SCHEMAS.items()}
    with open(stats.out, "rb") as fh:
        for schema, channel, message in make_reader(fh, validate_crcs=True).iter_messages():
            doc = json.loads(message.data)
            validators[schema_of_topic(channel.topic)].validate(doc)
            # byte-identical to the library encoder (same separators, same float repr)
            if channel.topic.startswith(("/imu/", "/actuator/", "/device/sample", "/sim/truth", "/estimate/")):
                assert message.data == json.dumps(doc, separators=(",", ":")).encode()
            seen.add(channel.topic)
    assert {"/imu/platform", "/actuator/leg2", "/device/sample", "/sim/truth", "/estimate/live"} <= seen
