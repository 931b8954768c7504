"""docs/foxglove-layout.json plots fields the recording and the replay overlay really have."""

from __future__ import annotations

import json
import re
from pathlib import Path

from hil.host.recording import TOPIC_SCHEMAS, schema_of_topic
from hil.host.replay_outputs import OVERLAY_SCHEMAS

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json"
OVERLAY_PREFIXES = {"/replay/pose/": "hil.ReplayPose", "/replay/orientation/": "hil.ReplayOrientation",
                    "/replay/truth": "hil.ReplayTruth"}
PATH = re.compile(r"^(?P<topic>/[^.{]+)(?:\{(?P<field>\w+)==\"[^\"]*\"\})?(?P<rest>(?:\.[\w@]+(?:\[\d+\])?)*)$")


def schema_for(topic: str) -> dict:
    name = schema_of_topic(topic)
    if name is not None:
        return TOPIC_SCHEMAS[name][0]
    for prefix, overlay in OVERLAY_PREFIXES.items():
        if topic.startswith(prefix):
            return OVERLAY_SCHEMAS[overlay]
    raise AssertionError(f"layout topic {topic} is neither recorded nor in the replay overlay")


def check_fields(schema: dict, fields: list[str], where: str) -> None:
    for name in fields:
        if name.startswith("@"):  # a Foxglove modifier (@derivative) ends the path
            return
        name = name.split("[")[0]
        props = schema.get("properties")
        if props is None:  # an open object (status counters): its keys are the device's
            assert schema.get("type") == "object", where
            return
        assert name in props, f"{where}: no field {name!r}"
        schema = props[name]


def test_every_plotted_path_names_a_field_of_its_topic_schema():
    layout = json.loads(LAYOUT.read_text())
    paths = [p["value"] for key, cfg in layout["configById"].items() if key.startswith("Plot!") for p in cfg["paths"]]
    assert len(paths) >= 10
    for value in paths:
        m = PATH.match(value)
        assert m, value
        schema = schema_for(m["topic"])
        if m["field"]:
            check_fields(schema, [m["field"]], value)
        check_fields(schema, m["rest"].lstrip(".").split("."), value)


def test_the_image_panel_shows_the_recorded_camera_topic():
    layout = json.loads(LAYOUT.read_text())
    images = [cfg for key, cfg in layout["configById"].items() if key.startswith("Image!")]
    assert [cfg["imageMode"]["imageTopic"] for cfg in images] == ["/camera/image"]
    assert schema_of_topic("/camera/image") == "foxglove.CompressedImage"
