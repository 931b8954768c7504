"""The session's per-sample JSON messages, formatted from their schemas in `hil.host.recording`.

At 1 kHz a session writes ten messages a millisecond, and json.dumps costs about three times as
much as formatting them directly. So each per-sample topic is written through a %-template built
once from its `TOPIC_SCHEMAS` entry: the keys in the schema's order, a string value quoted, an
array bracketed. The values are filled in the way json.dumps writes them (an int with str, a
float with repr, a missing number as null, true/false), so the bytes are those of
`json.dumps(message, separators=(",", ":"))`, which tests/harness/test_session_json.py checks on
a recorded session. The schema is the layout: a key renamed there is renamed here, and a key
added there fails the template's fill instead of being left out.

Topic names come from the same table: a schema's topics, or for the rig's named IMUs and
actuators its `SCHEMA_OF_PREFIX` prefix and the name.
"""

from __future__ import annotations

from typing import Iterator, Sequence

from hil.host.recording import SCHEMA_OF_PREFIX, TOPIC_SCHEMAS, finite_or_none

_PREFIX_OF_SCHEMA = {schema: prefix for prefix, schema in SCHEMA_OF_PREFIX.items()}


def json_number(value) -> str:
    """A float as json.dumps writes it; None (a missing value) as null."""
    return "null" if value is None else repr(float(value))


def topic_template(schema_name: str, keys: Sequence[str] | None = None) -> str:
    """The %-template of a message of `schema_name`, with one %s per key: `keys` (default: all
    the schema's properties, in its order), each a property of the schema, together holding
    every required one."""
    schema = TOPIC_SCHEMAS[schema_name][0]
    props = schema["properties"]
    keys = list(props) if keys is None else list(keys)
    unknown = [k for k in keys if k not in props]
    missing = [k for k in schema["required"] if k not in keys]
    if unknown or missing:
        raise ValueError(f"{schema_name}: no properties {unknown}, required {missing} left out")
    slots = []
    for key in keys:
        kind = props[key].get("type")
        slot = '"%s"' if kind == "string" else "[%s]" if kind == "array" else "%s"
        slots.append(f'"{key}":{slot}')
    return "{" + ",".join(slots) + "}"


def topic_of(schema_name: str) -> str:
    """The one topic of a single-topic schema."""
    (topic,) = TOPIC_SCHEMAS[schema_name][1]
    return topic


def _ints(values) -> str:
    return ",".join(map(str, values))


def _numbers(values) -> str:
    return ",".join(json_number(finite_or_none(v)) for v in values)


class SessionTopics:
    """The per-sample messages of one rig's session: each method gives the JSON bytes (and the
    topic, for the rig's per-IMU and per-actuator topics) of one decoded sample's values."""

    SAMPLE_TOPIC = topic_of("hil.DeviceSample")
    TRUTH_TOPIC = topic_of("hil.SimTruth")
    DYNAMICS_TOPIC = topic_of("hil.SimDynamics")
    BASE_TOPIC = topic_of("hil.SimBase")
    ESTIMATE_TOPIC = topic_of("hil.PoseEstimate")

    _SAMPLE = topic_template("hil.DeviceSample")
    _IMU = topic_template("hil.ImuSample")
    _ACTUATOR = topic_template("hil.ActuatorSample")
    _DYNAMICS = topic_template("hil.SimDynamics")
    _BASE = topic_template("hil.SimBase")
    _ESTIMATE = topic_template("hil.PoseEstimate", ["t_us", "method", "x_mm", "y_mm", "gamma_deg"])
    _ESTIMATE_STATUS = topic_template("hil.PoseEstimate", ["t_us", "method", "x_mm", "y_mm", "gamma_deg", "status"])
    _ESTIMATE_NR = topic_template("hil.PoseEstimate")

    def __init__(self, rig):
        self.imu_topics = tuple(f"{_PREFIX_OF_SCHEMA['hil.ImuSample']}{imu.name}" for imu in rig.imus)
        self.actuator_topics = tuple(f"{_PREFIX_OF_SCHEMA['hil.ActuatorSample']}{a.name}" for a in rig.actuators)
        self._accel_lsb = [imu.accel_lsb_mps2 for imu in rig.imus]
        self._gyro_lsb = [imu.gyro_lsb_dps for imu in rig.imus]
        # /sim/truth carries the pose under the kind's edge names, in the kind's order
        # one template per count of pose values: a device that sends fewer or more than the kind
        # has gets the kind's first keys, filled in order (the extra values are dropped)
        pose_keys = [c.edge_name for c in rig.mechanism.pose_coordinates]
        self._truth = [topic_template("hil.SimTruth", ["t_us", *pose_keys[:n], "length_mm", "angle_deg"])
                       for n in range(len(pose_keys) + 1)]

    def sample(self, t_us: int, t_device_us: int, seq: int, imu, pot, drive, state: int) -> bytes:
        """/device/sample: the raw registers, as received (`imu` zeros for a SAMPLE_POTS)."""
        return (self._SAMPLE % (t_us, t_device_us, seq, _ints(imu), _ints(pot), _ints(drive), state)).encode()

    def imus(self, t_us: int, imu, state: int) -> Iterator[tuple[str, bytes]]:
        """/imu/NAME of each IMU: registers scaled by the rig's LSB, valid from its state bit."""
        for i, topic in enumerate(self.imu_topics):
            a_lsb = self._accel_lsb[i]
            g_lsb = self._gyro_lsb[i]
            b = 6 * i
            yield topic, (self._IMU % (
                t_us, f"{imu[b] * a_lsb!r},{imu[b + 1] * a_lsb!r},{imu[b + 2] * a_lsb!r}",
                f"{imu[b + 3] * g_lsb!r},{imu[b + 4] * g_lsb!r},{imu[b + 5] * g_lsb!r}",
                "true" if state & (1 << i) else "false")).encode()

    def actuators(self, t_us: int, pot, lengths_mm: list[float], drive) -> Iterator[tuple[str, bytes]]:
        """/actuator/NAME of each actuator: raw potentiometer, its length, the drive."""
        for k, topic in enumerate(self.actuator_topics):
            yield topic, (self._ACTUATOR % (t_us, pot[k], repr(lengths_mm[k]), drive[k])).encode()

    def sim_truth(self, t_us: int, pose, length_mm, angle_deg) -> bytes:
        """/sim/truth: the emulator's SIM_TRUTH in its edge units (mm, degrees), NaN as null."""
        n = min(len(pose), len(self._truth) - 1)
        return (self._truth[n] % (t_us, *(json_number(finite_or_none(v)) for v in pose[:n]),
                                  _numbers(length_mm), _numbers(angle_deg))).encode()

    def sim_dynamics(self, t_us: int, force_needed, force_got, saturated: int) -> bytes:
        """/sim/dynamics: the emulator's SIM_DYNAMICS (N or N·m as the wire has them), NaN as null."""
        return (self._DYNAMICS % (t_us, _numbers(force_needed), _numbers(force_got), int(saturated))).encode()

    def sim_base(self, t_us: int, base_rpy_deg, base_mm, platform_rpy_deg) -> bytes:
        """/sim/base: the emulator's SIM_BASE (deg, mm as the wire has them), NaN as null."""
        return (self._BASE % (t_us, _numbers(base_rpy_deg), _numbers(base_mm), _numbers(platform_rpy_deg))).encode()

    def estimate_nr(self, t_us: int, x_mm, y_mm, gamma_deg, status: int, residual_mm) -> bytes:
        """/estimate/live of NR: `estimate` plus its length residual (mm, None as null)."""
        return (self._ESTIMATE_NR % (t_us, "nr", json_number(x_mm), json_number(y_mm), json_number(gamma_deg),
                                     int(status), json_number(residual_mm))).encode()

    def estimate(self, t_us: int, method: str, x_mm, y_mm, gamma_deg, status: int | None = None) -> bytes:
        """/estimate/live: one live estimate (None where it has no value), with its status bits
        when given."""
        if status is None:
            return (self._ESTIMATE % (t_us, method, json_number(x_mm), json_number(y_mm),
                                      json_number(gamma_deg))).encode()
        return (self._ESTIMATE_STATUS % (t_us, method, json_number(x_mm), json_number(y_mm),
                                         json_number(gamma_deg), int(status))).encode()
