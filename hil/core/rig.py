"""Rig description files (rigs/*.toml) and the rig model.

The rig is the one source of geometry, actuator and sensor mounting for the
emulator, the estimators, the firmware configuration and vision. The file format is
documented in rigs/README.md. The mechanism itself is a *kind* (see
``hil.core.kinematics``) chosen by ``[mechanism] kind``; everything else in a rig
(actuators, IMUs, camera, workspace, gravity) is kind-independent.

Next to the model live the pure, vectorised conversions between raw sensor values
and the quantities the estimators use (docs/architecture.md, "Frames and IMUs").
"""

from __future__ import annotations

import difflib

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.core.disturbance import UavParams, uav_from_table
from hil.core.error_model import ErrorModel, load_error_model
from hil.core.estimation.observe import planar_angle, planar_rate
from hil.core.imu import angular_rate, specific_force
from hil.core.kinematics import MECHANISM_KINDS
from hil.core.kinematics.interface import rotation_rpy, wrap_angle, wrap_deg  # noqa: F401 - wrap_deg re-exported
from hil.core.rig_table import RigFileError, TableReader  # noqa: F401 - the rig loader's reader and error, importable here
from hil.host.textfile import TOML_MAX_BYTES, TextFileError, parse_toml, read_text

STANDARD_GRAVITY_MPS2 = 9.80665
DEFAULT_GRAVITY_BASE = (0.0, -STANDARD_GRAVITY_MPS2, 0.0)

# Datasheet sensitivities (InvenSense MPU-9250 product specification, rev. 1.1):
# LSB per g for each accelerometer full scale, LSB per °/s for each gyro full scale.
SENSOR_MODELS = {
    "MPU-9250": {
        "accel_lsb_per_g": {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0},
        "gyro_lsb_per_dps": {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4},
    },
}


# --- model -------------------------------------------------------------------------


@dataclass(frozen=True)
class Actuator:
    name: str
    model: str
    min_length_mm: float
    stroke_mm: float
    max_speed_mm_s: float
    adc_bits: int
    # the emulator's length servo for this actuator (hil.devices.emulator.plant.ActuatorParams);
    # None: the emulator's default (an L16 linear actuator's)
    motor_tau_s: float | None = None
    full_speed_error_mm: float | None = None
    deadband_mm: float | None = None

    @property
    def max_length_mm(self) -> float:
        return self.min_length_mm + self.stroke_mm

    @property
    def resolution_mm(self) -> float:
        return self.stroke_mm / (2**self.adc_bits - 1)


# An IMU on the mechanism's base (the fixed frame, not one of the kind's bodies) has this body
# name and index; it reads the base's own motion when the base moves (hil.core.disturbance).
BASE_BODY = "base"
BASE_BODY_INDEX = -1


@dataclass(frozen=True, eq=False)  # holds arrays: compared by identity
class Imu:
    name: str
    body: str
    body_index: int  # into the kind's bodies; BASE_BODY_INDEX on the base
    model: str
    axes: tuple[str, str, str]
    R_body_sensor: np.ndarray  # columns = sensor axes expressed in the body frame
    accel_range_g: float
    gyro_range_dps: float
    accel_lsb_mps2: float
    gyro_lsb_dps: float
    mount_point_body_mm: np.ndarray  # (3,)


@dataclass(frozen=True)
class Camera:
    fps: float
    mm_per_px: float
    resolution_px: tuple[int, int]  # (width, height)
    look_at_base_mm: tuple[float, float]  # where the optical axis meets the plane, in {1}
    distance_mm: float  # optical centre to the mechanism plane
    roll_deg: float  # image u axis relative to base x (image v points along -y at roll 0)
    marker_diameter_mm: float


@dataclass(frozen=True, eq=False)  # holds an array: compared by identity
class Marker:
    """One optical marker (a sphere) fixed on a body: `position_body_mm` (3,) in that body's
    frame, `body_index` into the kind's `bodies`."""

    name: str
    body: str
    body_index: int
    position_body_mm: np.ndarray
    diameter_mm: float


@dataclass(frozen=True, eq=False)
class Rig:
    name: str
    rig_id: str
    source_text: str
    source_path: str
    mechanism: object  # a registered kind implementing hil.core.kinematics.interface.Mechanism
    actuators: tuple[Actuator, ...]
    imus: tuple[Imu, ...]  # empty when the file has no [[imus]] (valid for `hil kin`)
    camera: Camera | None  # None without [camera]
    workspace: dict[str, tuple[float, float]] | None  # edge pose names; None without [workspace]
    gravity_base: np.ndarray  # (3,) m/s² in {1}
    markers: tuple[Marker, ...] = ()  # [[markers]]; empty: the planar kinds' joint markers
    error_model: ErrorModel = field(default_factory=ErrorModel)  # [emulator]: the emulated bench's errors
    uav: UavParams | None = None  # [disturbance.uav]: the moving base of `--disturbance uav` (hil.core.disturbance)
    # Precomputed per-IMU plain floats for the streaming estimators.
    _imu_floats: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        up = -self.gravity_base
        up_angle = math.atan2(up[1], up[0])
        rows = []
        for imu in self.imus:
            R = imu.R_body_sensor
            rows.append(
                (
                    tuple(map(float, R[0])),
                    tuple(map(float, R[1])),
                    tuple(map(float, R[2])),
                    imu.accel_lsb_mps2,
                    imu.gyro_lsb_dps,
                )
            )
        object.__setattr__(self, "_imu_floats", (up_angle, tuple(rows)))

    def __eq__(self, other):
        # The file text is the rig: equal texts load to equal rigs.
        if not isinstance(other, Rig):
            return NotImplemented
        return self.source_text == other.source_text

    def __hash__(self):
        return hash(self.source_text)

    @property
    def up_angle_rad(self) -> float:
        """Direction of the in-plane 'up' (−g) in {1}: the reference of eq. (3)."""
        return self._imu_floats[0]

    def require(self, section: str, *, for_command: str):
        """The optional section `section` ("imus", "camera" or "workspace"), or a RigFileError
        naming it and the command that needs it."""
        value = {"imus": self.imus, "camera": self.camera, "workspace": self.workspace}[section]
        if not value:
            spelt = "[[imus]] tables" if section == "imus" else f"a [{section}] table"
            raise RigFileError(self.source_path, section, f"missing: {for_command} needs {spelt} in the rig file")
        return value

    def imu_index(self, name_or_body: str) -> int:
        for i, imu in enumerate(self.imus):
            if imu.name == name_or_body:
                return i
        for i, imu in enumerate(self.imus):
            if imu.body == name_or_body:
                return i
        raise KeyError(f"rig {self.rig_id!r} has no IMU named or mounted on {name_or_body!r}")

    def length_limits_mm(self) -> np.ndarray:
        """(n, 2) [min, max] actuator lengths."""
        return np.array([[a.min_length_mm, a.max_length_mm] for a in self.actuators])


# --- axis mapping ------------------------------------------------------------------

_AXIS = {"x": 0, "y": 1, "z": 2}


def axes_to_matrix(axes) -> np.ndarray:
    """R_body_sensor from a mapping such as ``["z", "x", "y"]`` or ``["-z", "y", "x"]``.

    Entry i names the body axis (with sign) that sensor axis i points along, so
    column i of the result is sensor axis i expressed in the body frame.
    Raises ValueError unless the mapping is a proper rotation.
    """
    if not isinstance(axes, (list, tuple)) or len(axes) != 3:
        raise ValueError(f"expected three axis names, got {axes!r}")
    R = np.zeros((3, 3))
    for i, spec in enumerate(axes):
        if not isinstance(spec, str):
            raise ValueError(f"axis {i} is {spec!r}, expected e.g. 'x' or '-z'")
        sign = -1.0 if spec.startswith("-") else 1.0
        name = spec.lstrip("+-")
        if name not in _AXIS or len(spec) - len(name) > 1:
            raise ValueError(f"axis {i} is {spec!r}, expected one of x y z with optional sign")
        R[_AXIS[name], i] = sign
    if not np.allclose(R.T @ R, np.eye(3)):
        raise ValueError(f"{list(axes)} uses a body axis twice")
    if np.linalg.det(R) < 0:
        raise ValueError(f"{list(axes)} is a reflection (left-handed); flip the sign of one axis")
    return R


# --- loading -----------------------------------------------------------------------


def _load_imu(r: TableReader, body_names, spatial: bool) -> Imu:
    name = r.string("name", max_len=32)
    # a spatial rig's base may carry an IMU too: it reads the mount's motion (a moving base)
    body = r.string("body", choices=tuple(body_names) + ((BASE_BODY,) if spatial else ()))
    model = r.string("model", default="MPU-9250")
    axes = r._get("axes", None, True)
    try:
        R = axes_to_matrix(axes)
    except ValueError as exc:
        r.fail("axes", str(exc))
    mount = r.matrix("mount_point_body_mm", (3,), limit_abs=5000.0)
    known = SENSOR_MODELS.get(model)
    accel_range = r.number("accel_range_g", lo=0.0, hi=64.0, lo_open=True)
    gyro_range = r.number("gyro_range_dps", lo=0.0, hi=10000.0, lo_open=True)
    if r.has("accel_lsb_mps2"):
        accel_lsb = r.number("accel_lsb_mps2", lo=0.0, hi=1.0, lo_open=True)
    elif known and int(accel_range) in known["accel_lsb_per_g"] and accel_range == int(accel_range):
        accel_lsb = STANDARD_GRAVITY_MPS2 / known["accel_lsb_per_g"][int(accel_range)]
    else:
        r.fail("accel_lsb_mps2", f"missing, and no datasheet value for {model} at ±{accel_range:g} g")
    if r.has("gyro_lsb_dps"):
        gyro_lsb = r.number("gyro_lsb_dps", lo=0.0, hi=10.0, lo_open=True)
    elif known and gyro_range == int(gyro_range) and int(gyro_range) in known["gyro_lsb_per_dps"]:
        gyro_lsb = 1.0 / known["gyro_lsb_per_dps"][int(gyro_range)]
    else:
        r.fail("gyro_lsb_dps", f"missing, and no datasheet value for {model} at ±{gyro_range:g} °/s")
    # int16 full scale must cover the declared range, or the LSB and range disagree.
    if abs(32768 * accel_lsb / STANDARD_GRAVITY_MPS2 - accel_range) > 0.05 * accel_range:
        r.fail("accel_lsb_mps2", f"{accel_lsb:g} m/s²/LSB does not give ±{accel_range:g} g over int16")
    if abs(32768 * gyro_lsb - gyro_range) > 0.05 * gyro_range:
        r.fail("gyro_lsb_dps", f"{gyro_lsb:g} °/s/LSB does not give ±{gyro_range:g} °/s over int16")
    r.finish()
    return Imu(
        name=name,
        body=body,
        body_index=BASE_BODY_INDEX if body == BASE_BODY else tuple(body_names).index(body),
        model=model,
        axes=tuple(axes),
        R_body_sensor=R,
        accel_range_g=accel_range,
        gyro_range_dps=gyro_range,
        accel_lsb_mps2=accel_lsb,
        gyro_lsb_dps=gyro_lsb,
        mount_point_body_mm=mount,
    )


def _load_actuator(r: TableReader) -> Actuator:
    act = Actuator(
        name=r.string("name", max_len=32),
        model=r.string("model", default="unspecified"),
        min_length_mm=r.number("min_length_mm", lo=1.0, hi=10000.0),
        stroke_mm=r.number("stroke_mm", lo=0.0, hi=10000.0, lo_open=True),
        max_speed_mm_s=r.number("max_speed_mm_s", lo=0.0, hi=10000.0, lo_open=True),
        adc_bits=r.integer("adc_bits", lo=1, hi=16),
        motor_tau_s=r.number("motor_tau_s", lo=1e-4, hi=10.0, required=False),
        full_speed_error_mm=r.number("full_speed_error_mm", lo=1e-4, hi=1000.0, required=False),
        deadband_mm=r.number("deadband_mm", lo=0.0, hi=100.0, required=False),
    )
    r.finish()
    return act


def _load_camera(r: TableReader) -> Camera:
    res = r.matrix("resolution_px", (2,))
    if np.any(res < 16) or np.any(res > 20000) or np.any(res != np.round(res)):
        r.fail("resolution_px", f"expected [width, height] whole pixels in 16..20000, got {res.tolist()}")
    cam = Camera(
        fps=r.number("fps", lo=0.0, hi=10000.0, lo_open=True),
        mm_per_px=r.number("mm_per_px", lo=0.0, hi=100.0, lo_open=True),
        resolution_px=(int(res[0]), int(res[1])),
        look_at_base_mm=tuple(map(float, r.matrix("look_at_base_mm", (2,), limit_abs=1e5))),
        distance_mm=r.number("distance_mm", lo=0.0, hi=1e5, lo_open=True),
        roll_deg=r.number("roll_deg", lo=-180.0, hi=180.0, default=0.0),
        marker_diameter_mm=r.number("marker_diameter_mm", lo=0.0, hi=1000.0, lo_open=True, default=6.0),
    )
    r.finish()
    return cam


# A PnP pose needs 4 points in general position; the planar kinds' rigid 2-D fit needs 3.
MIN_MARKERS_SPATIAL, MIN_MARKERS_PLANAR = 4, 3


def _load_markers(top: TableReader, mechanism, default_diameter_mm: float) -> tuple[Marker, ...]:
    body_names = tuple(b.name for b in mechanism.bodies)
    markers = []
    for r in top.table_list("markers"):
        name = r.string("name", max_len=32)
        body = r.string("body", choices=body_names)
        pos = r.matrix("position_body_mm", (3,), limit_abs=1e4)
        diameter = r.number("diameter_mm", lo=0.0, hi=1000.0, lo_open=True, default=default_diameter_mm)
        r.finish()
        markers.append(Marker(name, body, body_names.index(body), pos, diameter))
    names = [m.name for m in markers]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        top.fail("markers", f"name {dup[0]!r} used by more than one marker")
    need = MIN_MARKERS_PLANAR if getattr(mechanism, "planar", False) else MIN_MARKERS_SPATIAL
    for body in dict.fromkeys(m.body for m in markers):
        on = [m for m in markers if m.body == body]
        if len(on) < need:
            top.fail("markers", f"body {body!r} has {len(on)} markers; a tracked body needs at least {need}")
        for i, a in enumerate(on):
            for b in on[:i]:
                gap = float(np.linalg.norm(a.position_body_mm - b.position_body_mm))
                if gap < (a.diameter_mm + b.diameter_mm) / 2:
                    top.fail("markers", f"markers {b.name!r} and {a.name!r} on {body!r} overlap ({gap:.1f} mm apart)")
        spread = np.array([m.position_body_mm for m in on]) - on[0].position_body_mm
        if need == MIN_MARKERS_SPATIAL and np.linalg.matrix_rank(spread, tol=1.0) < 2:
            top.fail("markers", f"the markers on {body!r} are collinear: they cannot fix its orientation")
    return tuple(markers)


def loads_rig(text: str, source: str = "<string>") -> Rig:
    """Parse and validate a rig from TOML text; ``source`` names it in errors."""
    try:
        doc = parse_toml(text, source)
    except TextFileError as exc:
        raise RigFileError(exc.file, exc.key, exc.problem) from None
    top = TableReader(doc, source, "")

    rig_t = top.subtable("rig")
    name = rig_t.string("name")
    rig_id = rig_t.string("id", max_len=16)
    if not rig_id.isascii() or not rig_id.isprintable():
        rig_t.fail("id", f"{rig_id!r} must be printable ASCII (it is sent to the device)")
    rig_t.string("description", default="-")
    rig_t.finish()

    mech_t = top.subtable("mechanism")
    kind_name = mech_t.string("kind", choices=tuple(sorted(MECHANISM_KINDS)))
    kind = MECHANISM_KINDS[kind_name]
    gravity = mech_t.matrix("gravity_base", (3,), default=list(DEFAULT_GRAVITY_BASE), required=False)
    g_norm = float(np.linalg.norm(gravity))
    if not 9.0 <= g_norm <= 10.5:
        mech_t.fail("gravity_base", f"|g| = {g_norm:.3f} m/s², expected about 9.81 (unit is m/s²)")
    if getattr(kind, "planar", False) and math.hypot(gravity[0], gravity[1]) < 1.0:
        mech_t.fail(
            "gravity_base",
            "gravity is (almost) normal to the mechanism plane: the accelerometer angle "
            "of eq. (3) needs an in-plane component of at least 1 m/s²",
        )
    mechanism = kind.from_table(mech_t)
    mech_t.finish()

    # Counts, body names and pose names come from the kind (hil.core.kinematics.interface).
    actuators = tuple(_load_actuator(r) for r in top.table_list("actuators"))
    if len(actuators) != len(mechanism.actuators):
        top.fail("actuators", f"{kind_name} needs {len(mechanism.actuators)} actuators, got {len(actuators)}")
    names = [a.name for a in actuators]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        top.fail("actuators", f"name {dup[0]!r} used by more than one actuator")
    body_names = tuple(b.name for b in mechanism.bodies)
    spatial = not getattr(mechanism, "planar", False)
    imus = tuple(_load_imu(r, body_names, spatial) for r in top.table_list("imus")) if top.has("imus") else ()
    for key, values in (("name", [i.name for i in imus]), ("body", [i.body for i in imus])):
        dup = {v for v in values if values.count(v) > 1}
        if dup:
            top.fail("imus", f"{key} {sorted(dup)[0]!r} used by more than one IMU")
    camera = _load_camera(top.subtable("camera")) if top.has("camera") else None
    diameter = camera.marker_diameter_mm if camera is not None else 6.0
    markers = _load_markers(top, mechanism, diameter) if top.has("markers") else ()

    workspace = None
    if top.has("workspace"):
        ws_t = top.subtable("workspace")
        workspace = {}
        for coord in mechanism.pose_coordinates:
            limit = 180.0 if coord.angular else 1e5
            workspace[coord.edge_name] = ws_t.range(coord.edge_name, lo=-limit, hi=limit)
        ws_t.finish()
    error_model = load_error_model(top.subtable("emulator")) if top.has("emulator") else ErrorModel()
    uav = None
    if top.has("disturbance"):
        dist_t = top.subtable("disturbance")
        uav = uav_from_table(dist_t.subtable("uav")) if dist_t.has("uav") else None
        dist_t.finish()
    top.finish()

    rig = Rig(
        name=name,
        rig_id=rig_id,
        source_text=text,
        source_path=source,
        mechanism=mechanism,
        actuators=actuators,
        imus=imus,
        camera=camera,
        workspace=workspace,
        gravity_base=np.asarray(gravity, dtype=float),
        markers=markers,
        error_model=error_model,
        uav=uav,
    )
    check = getattr(kind, "check_rig", None)
    if check is not None:
        check(rig, top)
    return rig


def load_rig(path) -> Rig:
    """Load and validate a rig file; a bad file raises RigFileError(file, key, problem)."""
    path = Path(path)
    try:
        text = read_text(path, max_bytes=TOML_MAX_BYTES)
    except TextFileError as exc:
        raise RigFileError(exc.file, exc.key, exc.problem) from None
    return loads_rig(text, str(path))


RIGS_DIR = Path(__file__).resolve().parents[2] / "rigs"  # the rigs shipped with the bench


def resolve_rig(name_or_path) -> Rig:
    """A rig by path, or by name in the repository's rigs/ directory (``planar_3rpr_paper``)."""
    p = Path(name_or_path)
    if p.suffix != ".toml" and not p.exists():
        candidate = RIGS_DIR / f"{name_or_path}.toml"
        if candidate.exists():
            p = candidate
        elif p.parent == Path("."):
            # a bare name that is neither a file nor a shipped rig: say which names exist
            names = sorted(f.stem for f in RIGS_DIR.glob("*.toml"))
            close = difflib.get_close_matches(str(name_or_path), names, n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise RigFileError(str(name_or_path), "(file)",
                               f"no such rig file, nor a rig of that name in rigs/; {hint}"
                               f"the shipped rigs are {', '.join(names)}")
    return load_rig(p)


# --- conversions (pure, vectorised; docs/architecture.md "Frames and IMUs") ----------


wrap_rad = wrap_angle  # the bench's one wrap (hil.core.kinematics.interface), under its old name here


def accel_raw_to_mps2(rig: Rig, imu_index: int, raw):
    return np.asarray(raw, dtype=float) * rig.imus[imu_index].accel_lsb_mps2


def gyro_raw_to_dps(rig: Rig, imu_index: int, raw):
    return np.asarray(raw, dtype=float) * rig.imus[imu_index].gyro_lsb_dps


def accel_angle(rig: Rig, imu_index: int, accel_si):
    """Body angle (rad, wrapped) from specific force (..., 3) in the sensor frame.

    General form of eq. (3): f_b = R_body_sensor · f_s, then
    theta = atan2(up_y, up_x) − atan2(f_b_y, f_b_x) with up = −g_base (in-plane part).
    Any unit of specific force works (only its direction is used).
    """
    return planar_angle(accel_si, rig.imus[imu_index].R_body_sensor, rig.gravity_base)


def body_rate(rig: Rig, imu_index: int, gyro_si):
    """Body angular rate about the plane normal, (R_body_sensor · w_s)_z, in the unit of the input."""
    return planar_rate(gyro_si, rig.imus[imu_index].R_body_sensor)


def pot_to_length_mm(rig: Rig, raw):
    """Potentiometer counts (..., n_actuators) → lengths: min + raw / (2^bits − 1) · stroke."""
    raw = np.asarray(raw, dtype=float)
    lim = rig.length_limits_mm()
    full = np.array([2**a.adc_bits - 1 for a in rig.actuators], dtype=float)
    return lim[:, 0] + raw / full * (lim[:, 1] - lim[:, 0])


def length_to_pot(rig: Rig, length_mm):
    """Lengths (..., n_actuators) → nearest potentiometer counts, clipped to the ADC range."""
    length = np.asarray(length_mm, dtype=float)
    lim = rig.length_limits_mm()
    full = np.array([2**a.adc_bits - 1 for a in rig.actuators], dtype=float)
    counts = np.rint((length - lim[:, 0]) / (lim[:, 1] - lim[:, 0]) * full)
    return np.clip(counts, 0, full).astype(np.int64)


def specific_force_sensor(rig: Rig, imu_index: int, accel_base_mps2, body_angle_rad):
    """Ideal accelerometer reading on a planar body: f_s = R_body_sensorᵀ · Rz(theta)ᵀ · (a_base − g_base),
    hil.core.imu's one model with R_body = Rz(theta).

    The inverse of ``accel_angle`` for a static body; the emulator's sensor model
    adds noise, bias and quantisation on top.
    """
    rot = rotation_rpy(0.0, 0.0, body_angle_rad)
    return specific_force(rot, accel_base_mps2, rig.gravity_base, rig.imus[imu_index].R_body_sensor)


def gyro_sensor(rig: Rig, imu_index: int, body_rate_value):
    """Ideal gyro reading on a planar body, w_s = R_body_sensorᵀ · [0, 0, theta_dot] (unit of the
    input): hil.core.imu's model with ω along the plane normal (which Rz(theta) leaves as it is)."""
    w = np.asarray(body_rate_value, dtype=float)
    omega = np.stack(np.broadcast_arrays(0.0 * w, 0.0 * w, w), axis=-1)
    return angular_rate(np.eye(3), omega, rig.imus[imu_index].R_body_sensor)
