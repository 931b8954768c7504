"""MPU-9250 model: what one IMU's registers read for a given plant state.

Pure and stepped by the caller (randomness only from the given generator):

    imu = ImuModel(rig, imu_index, rng, ImuNoise())
    raw = imu.read(plant.state, dt_s)     # int16[6]: accel x, y, z, gyro x, y, z

Ideal values are hil.core.imu's one model (docs/architecture.md, "Frames and IMUs"): the specific
force is the kinematic acceleration of the mount point (the kind's point motion on the plant's
true geometry) minus gravity, rotated into the sensor frame by the body's rotation and the
mounting; the gyro reads the body's angular velocity rotated the same way. `ImuBank` reads a
planar rig's IMUs through that model's planar fast form (`hil.core.imu.planar_readings`).

On top come, per axis: a scale error, a constant bias, a bias random walk (drift), white noise,
and vibration of the running motors (zero-mean noise whose standard deviation grows with the
square root of the actuator speed, on the leg that carries the IMU; the platform feels all
three legs). Values are then quantised to the LSB and saturate at the full-scale range, as
int16 registers. `dt_s` is the time since the previous read (for the drift).

The default vibration levels make accelerometer-only angle errors (eq. (3)) on the paper's
randomised 14 s trajectory come out of the order the paper reports (variances of 9–32 deg²);
tests/emulator check this with the project's estimators.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hil.devices.emulator.plant import PlantState
from hil.core.disturbance import BaseMotion
from hil.core.imu import angular_rate, moving_base_terms, planar_readings, specific_force
from hil.core.kinematics.interface import BodyMotion, pose_frame_motion
from hil.core.rig import BASE_BODY_INDEX, STANDARD_GRAVITY_MPS2

INT16_MIN, INT16_MAX = -32768, 32767


def body_and_point_motion(state: PlantState, body: int, mount_body_mm) -> tuple[BodyMotion, np.ndarray]:
    """Every body's motion and the base-frame acceleration (mm/s²) of a point fixed on `body`,
    from the kind's interface (`body_motion`, `point_motion`)."""
    geom = state.geometry
    motion = geom.body_motion(state.pose, state.pose_dot, state.pose_ddot)
    acc = geom.point_motion(state.pose, state.pose_dot, state.pose_ddot, body, mount_body_mm)[2]
    return motion, acc


@dataclass
class ImuNoise:
    """Error model of one MPU-9250 (SI units; gyro in °/s)."""

    accel_white_mps2: float = 0.03  # 300 µg/√Hz over a ~100 Hz bandwidth (datasheet)
    gyro_white_dps: float = 0.1  # 0.01 °/s/√Hz over ~100 Hz
    accel_bias_mps2: float = 0.02  # calibrated accelerometer (the paper: no offset errors)
    gyro_bias_dps: float = 0.5  # uncalibrated gyro offset, per axis standard deviation
    accel_drift_mps2_per_sqrt_s: float = 0.0005
    gyro_drift_dps_per_sqrt_s: float = 0.005
    accel_scale_error: float = 0.003
    gyro_scale_error: float = 0.01
    # motor vibration at full actuator speed, m/s² per axis (leg1, leg2, leg3, platform)
    vibration_mps2: tuple[float, float, float, float] = (1.5, 1.1, 1.9, 1.9)
    gyro_vibration_dps: float = 0.3

    def scaled(self, factor: float) -> ImuNoise:
        """Every noise and error term multiplied by `factor` (0 gives an ideal sensor)."""
        return ImuNoise(
            accel_white_mps2=self.accel_white_mps2 * factor,
            gyro_white_dps=self.gyro_white_dps * factor,
            accel_bias_mps2=self.accel_bias_mps2 * factor,
            gyro_bias_dps=self.gyro_bias_dps * factor,
            accel_drift_mps2_per_sqrt_s=self.accel_drift_mps2_per_sqrt_s * factor,
            gyro_drift_dps_per_sqrt_s=self.gyro_drift_dps_per_sqrt_s * factor,
            accel_scale_error=self.accel_scale_error * factor,
            gyro_scale_error=self.gyro_scale_error * factor,
            vibration_mps2=tuple(v * factor for v in self.vibration_mps2),
            gyro_vibration_dps=self.gyro_vibration_dps * factor,
        )


@dataclass
class ImuErrors:
    """The realised (drawn) errors of one sensor instance."""

    accel_scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    gyro_scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    accel_bias_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias_dps: np.ndarray = field(default_factory=lambda: np.zeros(3))


class ImuModel:
    def __init__(self, rig, imu_index: int, rng: np.random.Generator, noise: ImuNoise | None = None):
        self.rig = rig
        self.index = imu_index
        self.imu = rig.imus[imu_index]
        self.noise = noise if noise is not None else ImuNoise()
        self._rng = rng
        n = self.noise
        self.errors = ImuErrors(
            accel_scale=1.0 + rng.normal(0.0, n.accel_scale_error, 3),
            gyro_scale=1.0 + rng.normal(0.0, n.gyro_scale_error, 3),
            accel_bias_mps2=rng.normal(0.0, n.accel_bias_mps2, 3),
            gyro_bias_dps=rng.normal(0.0, n.gyro_bias_dps, 3),
        )
        self._accel_lsb = self.imu.accel_lsb_mps2
        self._gyro_lsb = self.imu.gyro_lsb_dps
        # saturation: the declared full-scale range, and never beyond the int16 register
        self._accel_max = min(INT16_MAX, self.imu.accel_range_g * STANDARD_GRAVITY_MPS2 / self._accel_lsb)
        self._gyro_max = min(INT16_MAX, self.imu.gyro_range_dps / self._gyro_lsb)
        self._body = self.imu.body_index
        self._mount = np.asarray(self.imu.mount_point_body_mm, dtype=float)
        self._vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
        # a leg feels its own actuator (the three leg levels repeat over more legs); the
        # platform, every leg's
        # platform, every leg's, and so does the base the motors sit on
        self._on_base = self._body == BASE_BODY_INDEX
        self._on_leg = not self._on_base and rig.mechanism.bodies[self._body].role != "platform" \
            and self._body < len(self._vmax)
        levels = self.noise.vibration_mps2
        self._vibration = levels[self._body % 3] if self._on_leg else levels[3]

    def ideal(self, state: PlantState, base: BaseMotion | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free specific force (m/s², sensor frame) and angular rate (°/s, sensor frame),
        shape (3,) or (N, 3) for a state of N instants: hil.core.imu's reference model on the
        body's motion and the mount point's acceleration. `base`: the moving base's motion at
        the state's instants (hil.core.disturbance; None: a still base, the world's frame)."""
        g = self.rig.gravity_base
        if self._on_base:  # the base's own frame: no motion relative to it
            shape = np.shape(state.pose)[:-1]
            rot = np.broadcast_to(np.eye(3), shape + (3, 3))
            omega, acc_mm = np.zeros(shape + (3,)), np.zeros(shape + (3,))
            point, velocity = np.broadcast_to(self._mount, shape + (3,)), np.zeros(shape + (3,))
        else:
            motion, acc_mm = body_and_point_motion(state, self._body, self._mount)
            rot = motion.rotations[..., self._body, :, :]
            omega = motion.angular_velocity[..., self._body, :]
            if base is not None:
                point, velocity = state.geometry.point_motion(state.pose, state.pose_dot, state.pose_ddot,
                                                              self._body, self._mount)[:2]
        if base is not None:
            one = np.ndim(state.pose) == 1
            terms = [v[0] if one else v for v in (base.omega, base.alpha, base.accel_mm_s2, base.rotation)]
            extra, g = moving_base_terms(*terms, g, point, velocity)
            acc_mm, omega = acc_mm + extra, omega + terms[0]
        R = self.imu.R_body_sensor
        f_s = specific_force(rot, acc_mm * 1e-3, g, R)
        # the gyro is linear: rotating the rate in °/s is rotating it in rad/s, then scaling
        w_s = angular_rate(rot, np.degrees(omega), R)
        return f_s, w_s

    def _speed_fraction(self, state: PlantState) -> np.ndarray:
        v = np.abs(state.length_rate_mm_s) / self._vmax
        if self._on_leg:
            return v[..., self._body]
        return np.sqrt(np.mean(v * v, axis=-1))

    def read(self, state: PlantState, dt_s) -> np.ndarray:
        """Raw registers int16[6] (accel xyz, gyro xyz) for the plant state; (N, 6) for a state
        of N instants, with `dt_s` then the N times since each previous read."""
        f_s, w_s = self.ideal(state)
        return self.measure(f_s, w_s, state, dt_s)

    def measure(self, f_s, w_s, state: PlantState, dt_s) -> np.ndarray:
        """Apply the sensor's errors to ideal readings (see `ideal`) and quantise them."""
        n = self.noise
        e = self.errors
        rng = self._rng
        batch = np.ndim(state.pose) == 2
        count = state.pose.shape[0] if batch else 1
        dts = np.broadcast_to(np.asarray(dt_s, dtype=float), (count,))
        # bias random walk: the bias seen by each read, cumulated over the reads
        steps = rng.standard_normal((count, 6)) * np.sqrt(np.maximum(dts, 0.0))[:, None]
        steps[:, :3] *= n.accel_drift_mps2_per_sqrt_s
        steps[:, 3:] *= n.gyro_drift_dps_per_sqrt_s
        walk = np.cumsum(steps, axis=0)
        accel_bias = e.accel_bias_mps2 + walk[:, :3]
        gyro_bias = e.gyro_bias_dps + walk[:, 3:]
        e.accel_bias_mps2 = accel_bias[-1].copy()
        e.gyro_bias_dps = gyro_bias[-1].copy()
        vib = np.sqrt(np.atleast_1d(self._speed_fraction(state)))[:, None]
        white = rng.standard_normal((count, 6))
        accel_sigma = np.hypot(n.accel_white_mps2, self._vibration * vib)
        gyro_sigma = np.hypot(n.gyro_white_dps, n.gyro_vibration_dps * vib)
        accel = np.atleast_2d(f_s) * e.accel_scale + accel_bias + accel_sigma * white[:, :3]
        gyro = np.atleast_2d(w_s) * e.gyro_scale + gyro_bias + gyro_sigma * white[:, 3:]
        out = np.empty((count, 6))
        out[:, :3] = np.clip(np.rint(accel / self._accel_lsb), -self._accel_max - 1, self._accel_max)
        out[:, 3:] = np.clip(np.rint(gyro / self._gyro_lsb), -self._gyro_max - 1, self._gyro_max)
        out = out.astype(np.int16)
        return out if batch else out[0]


class ImuBank:
    """Every IMU of a rig read together for a block of N instants.

    Same numbers as each model's `read`. For a planar rig the bodies' motion is evaluated once
    per block (hil.core.kinematics `body_motion`) and each mount point's acceleration follows from it
    by the rigid-body relation a_P = a_O + alpha x r - omega^2 r that `point_kinematics`
    evaluates, in hil.core.imu's planar fast form (tests/emulator check it equal to the reference);
    a block of samples then costs a few array operations instead of four kinematics calls per
    IMU. Other kinds go through each model's reference `ideal`."""

    def __init__(self, models: list[ImuModel]):
        self.models = models
        if not models:
            return
        rig = models[0].rig
        # Per-IMU constants as arrays over the bank (IMU axis first where noted).
        self._bodies = np.array([m._body for m in models])
        self._px = np.array([m._mount[0] for m in models])
        self._py = np.array([m._mount[1] for m in models])
        # the platform's IMUs by the body's role (a loop file's platform need not come after
        # one body per actuator: the tripod has six actuators and four bodies)
        roles = [b.role for b in rig.mechanism.bodies]
        self._on_base = np.array([m._on_base for m in models], dtype=bool)  # the base's IMUs (a moving base)
        self._on_platform = np.array([b >= 0 and roles[b] == "platform" for b in self._bodies], dtype=bool)
        self._pose_frame_check = None  # (geometry, whether its platform frame is the pose's frame)
        # the moving base (`set_base`): a disturbance evaluated at the IMUs' instants, or None
        self.base = None
        # each IMU's column of the speed fractions: its own actuator on a leg, else all (-1)
        self._vib_own = np.array([m._body if m._on_leg else -1 for m in models])
        self._mount = np.array([m._mount for m in models])  # (K, 3), body frames
        self._origin_check = None  # (geometry, its platform origin's pose columns or None)
        self._own_rows = None  # `ideal_arrays_own_rows`' row of each IMU's instants, (N, K)
        self._bias_last = None  # (the biases `read` left, the views of them it gave the models)
        # the platform's IMUs: one as a plain index (a view), several as an index array
        on = np.flatnonzero(self._on_platform)
        self._platform_index = int(on[0]) if len(on) == 1 else on
        self._vib_columns = None  # (actuator count, each IMU's column of the speed fractions)
        n_bodies = int(self._bodies.max()) + 1
        same = self._bodies.tolist() == list(range(n_bodies))
        self._body_index = slice(None) if same else self._bodies
        self._R = np.stack([rig.imus[m.index].R_body_sensor for m in models])  # (K, 3, 3)
        self._R_planes = np.ascontiguousarray(self._R.transpose(1, 2, 0))  # (3, 3, K)
        self._g = np.asarray(rig.gravity_base, dtype=float)
        self._vmax = np.array([a.max_speed_mm_s for a in rig.actuators])
        self._drift = np.array([[m.noise.accel_drift_mps2_per_sqrt_s] * 3 + [m.noise.gyro_drift_dps_per_sqrt_s] * 3
                                for m in models])[:, None, :]
        self._white_sigma = np.array([[m.noise.accel_white_mps2, m.noise.gyro_white_dps] for m in models])
        self._vib_sigma = np.array([[m._vibration, m.noise.gyro_vibration_dps] for m in models])
        self._lsb = np.array([[m._accel_lsb] * 3 + [m._gyro_lsb] * 3 for m in models])[:, None, :]
        self._top = np.array([[m._accel_max] * 3 + [m._gyro_max] * 3 for m in models])[:, None, :]
        self._bottom = -self._top - 1
        self._white_a = self._white_sigma[:, 0, None, None]
        self._white_g = self._white_sigma[:, 1, None, None]
        self._vib_a = self._vib_sigma[:, 0, None, None]
        self._vib_g = self._vib_sigma[:, 1, None, None]
        self._scale = np.array([np.concatenate([m.errors.accel_scale, m.errors.gyro_scale]) for m in models])[:, None, :]

    def set_base(self, disturbance) -> None:
        """Put the mechanism on a moving base: `disturbance.at(t_s)` gives its `BaseMotion`
        (hil.core.disturbance) at the plant's times, s; None: a still base."""
        self.base = disturbance

    def ideal_arrays(self, state: PlantState) -> np.ndarray:
        """(K, N, 6): specific force (m/s²) and rate (°/s) in each sensor frame, all IMUs at once."""
        return self._ideal_arrays(state, None, None)

    def ideal_arrays_own_rows(self, state: PlantState, pose, pose_dot, pose_ddot, t_s=None) -> np.ndarray:
        """(K, N, 6): `ideal_arrays` of `state`'s geometry at K·N instants, given by their poses
        and derivatives (K·N, dof), of which IMU k reads only rows k·N .. (k+1)·N − 1 (each IMU
        at its own instants, `imu_timing.ideal_at_reads`): the kinematics once over every row,
        each IMU's readings only on its own rows. `t_s` (K·N,): the rows' times, which a moving
        base needs."""
        k = len(self.models)
        if len(pose) % k:
            raise ValueError(f"ideal_arrays_own_rows: {len(pose)} rows is not a multiple of {k} IMUs")
        n = len(pose) // k
        if self._own_rows is None or self._own_rows.shape[0] != n:
            # rows[i, j]: IMU j's i-th row, the layout (N, K) every form below takes
            self._own_rows = np.arange(n)[:, None] + n * np.arange(k)
        return self._ideal_arrays(state, self._own_rows, (pose, pose_dot, pose_ddot), t_s)

    def _ideal_arrays(self, state: PlantState, rows, motion_rows, t_rows=None) -> np.ndarray:
        """`ideal_arrays` (rows None: every IMU on every row of the state) or
        `ideal_arrays_own_rows` (rows (N, K): the row each IMU reads at each of its N instants,
        of `motion_rows`: pose, rate and acceleration (K·N, dof))."""
        geom = state.geometry
        if motion_rows is None:
            motion_rows = (np.atleast_2d(state.pose), np.atleast_2d(state.pose_dot), np.atleast_2d(state.pose_ddot))
        if not getattr(geom, "planar", False):
            return self._ideal_arrays_spatial(state, rows, motion_rows, self._base_rows(state, rows, t_rows))
        pose, pd, pdd = motion_rows
        angle, rate, accel = geom.planar_body_motion(pose, pd, pdd)
        b = self._bodies
        if rows is None:
            th, w, al = angle[:, b], rate[:, b], accel[:, b]  # (N, K)
            ax, ay = pdd[:, 0:1], pdd[:, 1:2]
        else:
            th, w, al = angle[rows, b], rate[rows, b], accel[rows, b]
            ax, ay = pdd[rows, 0], pdd[rows, 1]
        # a frame origin moves only for the platform (a leg's origin is its fixed base joint)
        ox = np.where(self._on_platform, ax, 0.0)
        oy = np.where(self._on_platform, ay, 0.0)
        return planar_readings(th, w, al, (ox, oy), (self._px, self._py), self._g, self._R, gyro_rate=np.degrees(w))

    def _base_rows(self, state, rows, t_rows) -> BaseMotion | None:
        """The moving base at every IMU's instants: (N, K, ...) arrays (rows None: the state's
        instants), or None on a still base."""
        if self.base is None:
            return None
        if rows is None:
            m = self.base.at(np.atleast_1d(state.t_s))
            k = len(self.models)
            return BaseMotion(*(np.repeat(np.asarray(v)[:, None], k, axis=1) for v in (
                m.t_s, m.rpy, m.position_mm, m.rotation, m.omega, m.alpha, m.accel_mm_s2)))
        if t_rows is None:
            raise ValueError("ImuBank: a moving base needs the times of the IMUs' own rows")
        m = self.base.at(np.asarray(t_rows, dtype=float))
        return BaseMotion(*(np.asarray(v)[rows] for v in (m.t_s, m.rpy, m.position_mm, m.rotation, m.omega,
                                                          m.alpha, m.accel_mm_s2)))

    def _ideal_arrays_spatial(self, state: PlantState, rows, motion_rows, base=None) -> np.ndarray:
        """hil.core.imu's reference model for every IMU of a block from one `body_motion` call: each
        mount point accelerates at a_P = a_O + α × r + ω × (ω × r), r = R_body · p (the relation
        the kind's `point_motion` evaluates), where the body frame's origin O is fixed for a leg
        and is the pose's translation (x, y, z) for the platform. That frame convention is the
        kind's: it is checked against its `point_motion` once per geometry, and a kind whose
        frames sit elsewhere goes through each model's `ideal` (tests/emulator check the two
        equal)."""
        geom = state.geometry
        pose, pd, pdd = motion_rows
        xyz = self._origin_columns(geom, pose[0])
        if xyz is None:
            if rows is None:
                return self._ideal_arrays_reference(state, base)
            if base is None:
                every = self._ideal_arrays_reference(replace(state, pose=pose, pose_dot=pd, pose_ddot=pdd))
                return every[np.arange(len(self.models))[:, None], rows.T]
            # each model on its own rows (the base at those rows' instants)
            k = len(self.models)
            out = []
            for j, model in enumerate(self.models):
                r = rows[:, j]
                sub = replace(state, pose=pose[r], pose_dot=pd[r], pose_ddot=pdd[r])
                b = None if base is None else BaseMotion(*(np.asarray(v)[:, j] for v in (
                    base.t_s, base.rpy, base.position_mm, base.rotation, base.omega, base.alpha, base.accel_mm_s2)))
                f_s, w_s = model.ideal(sub, b)
                out.append(np.concatenate([np.atleast_2d(f_s), np.atleast_2d(w_s)], axis=-1))
            return np.stack(out) if k else np.empty((0, len(rows), 6))
        if self._platform_is_pose_frame(geom, pose[0]):
            R, w, al = self._platform_frame_motion(geom, pose, pd, pdd, rows)
        else:
            R, w, al = self._bodies_motion(geom, pose, pd, pdd, rows)
        r = np.einsum("nkij,kj->nki", R, self._mount)
        acc = _rigid_acceleration(al, w, r)
        gravity = self._g[:, None, None]
        if base is not None:
            acc, w, gravity = self._on_moving_base(geom, base, pose, pd, pdd, rows, xyz, R, w, r, acc)
        k = self._platform_index
        if rows is not None:
            if isinstance(k, int):
                acc[:, k] += pdd[rows[0, k]:rows[-1, k] + 1, xyz]
            elif len(k):
                acc[:, k] += pdd[rows[:, k]][..., xyz]
        elif isinstance(k, int):
            acc[:, k] += pdd[:, xyz]
        elif len(k):
            acc[:, k] += pdd[:, None, xyz]
        # hil.core.imu's `specific_force` and `angular_rate` (`rotate_transposed`'s products, in
        # its order) for both vectors at once, component first: v[i] is (2, N, K), the specific
        # force and the rate in °/s, so every step is one call on contiguous (N, K) planes
        n, k = acc.shape[:2]
        v = np.empty((3, 2, n, k))
        np.subtract(acc.transpose(2, 0, 1) * 1e-3, gravity, out=v[:, 0])
        np.degrees(w.transpose(2, 0, 1), out=v[:, 1])
        rt = np.ascontiguousarray(R.transpose(2, 3, 0, 1))  # rt[j, i] = R[..., j, i], (N, K)
        # body[i] = Σ_j R[j, i]·v[j] for the three i at once (each element's products and sums
        # in the same order as one i at a time)
        body = rt[0][:, None] * v[0]
        body += rt[1][:, None] * v[1]
        body += rt[2][:, None] * v[2]
        mount = self._R_planes[:, :, None, None, :]  # mount[j, i] = R_body_sensor[k, j, i], (K,)
        sensor = mount[0] * body[0]
        sensor += mount[1] * body[1]
        sensor += mount[2] * body[2]
        out = np.empty((len(self.models), n, 6))
        out.reshape(len(self.models), n, 2, 3)[...] = sensor.transpose(3, 2, 1, 0)
        return out

    def _bodies_motion(self, geom, pose, pd, pdd, rows):
        """(R, ω, α) of each IMU's body, (N, K, ...), from the kind's `body_motion` of every body."""
        motion = geom.body_motion(pose, pd, pdd)
        if rows is None:
            b = self._body_index  # every body in order (one IMU each): views, not copies
            out = motion.rotations[:, b], motion.angular_velocity[:, b], motion.angular_acceleration[:, b]
        else:  # each IMU's body on its own rows: one gather each from the (row, body) rows
            flat = rows * motion.rotations.shape[1] + self._bodies
            out = (motion.rotations.reshape(-1, 3, 3).take(flat, axis=0),
                   motion.angular_velocity.reshape(-1, 3).take(flat, axis=0),
                   motion.angular_acceleration.reshape(-1, 3).take(flat, axis=0))
        return self._still_on_base(*out)

    def _still_on_base(self, R, w, al):
        """(R, ω, α) with the base IMUs' columns the base frame's own: identity and zeros."""
        if not self._on_base.any():
            return R, w, al
        R, w, al = np.array(R), np.array(w), np.array(al)
        R[:, self._on_base] = np.eye(3)
        w[:, self._on_base] = 0.0
        al[:, self._on_base] = 0.0
        return R, w, al

    def _on_moving_base(self, geom, base, pose, pd, pdd, rows, xyz, R, w, r, acc):
        """The readings' base-frame vectors on a moving base (hil.core.imu.moving_base_terms):
        (acceleration mm/s², rate rad/s, gravity m/s² as (3, N, K) planes). A mount point's
        position and velocity relative to the base: the pose's origin plus r on the platform, r on
        the base, the kind's `point_motion` on a leg."""
        n, k = acc.shape[:2]
        point = np.array(r)
        velocity = np.cross(w, r)
        for j in range(k):
            p_j, v_j, a_j = (pose, pd, pdd) if rows is None else (pose[rows[:, j]], pd[rows[:, j]], pdd[rows[:, j]])
            if self._on_platform[j]:
                point[:, j] += p_j[:, xyz]
                velocity[:, j] += v_j[:, xyz]
            elif not self._on_base[j]:
                point[:, j], velocity[:, j] = geom.point_motion(p_j, v_j, a_j, int(self._bodies[j]), self._mount[j])[:2]
        extra, gravity = moving_base_terms(base.omega, base.alpha, base.accel_mm_s2, base.rotation, self._g,
                                           point, velocity)
        return acc + extra, w + base.omega, gravity.transpose(2, 0, 1)

    def _platform_frame_motion(self, geom, pose, pd, pdd, rows):
        """`_bodies_motion` where every IMU sits on the platform and the platform's frame is the
        pose's own (`interface.pose_frame_motion`): no solve of the legs at all, which a loop
        file's `body_motion` pays per sample (three inverse solves and their derivatives)."""
        R, w, al = pose_frame_motion(geom.planar, pose, pd, pdd)[:3]
        if rows is None:
            n, k = len(pose), len(self.models)
            out = (np.broadcast_to(R[:, None], (n, k, 3, 3)), np.broadcast_to(w[:, None], (n, k, 3)),
                   np.broadcast_to(al[:, None], (n, k, 3)))
        else:
            out = R[rows], w[rows], al[rows]
        return self._still_on_base(*out)

    def _platform_is_pose_frame(self, geom, pose) -> bool:
        """Whether every IMU off the base sits on the platform and the kind's platform body moves
        as the pose's frame: checked once per geometry against its `body_motion`, at `pose` with
        generic rates and accelerations (to 1e-7: a kind's own derivatives may be central
        differences)."""
        if self._pose_frame_check is not None and self._pose_frame_check[0] is geom:
            return self._pose_frame_check[1]
        ok = bool(self._on_platform.any() and (self._on_platform | self._on_base).all())
        if ok:
            n = len(geom.pose_coordinates)
            pd, pdd = np.linspace(0.3, -0.2, n), np.linspace(-0.7, 0.5, n)
            body = int(self._bodies[self._on_platform][0])
            motion = geom.body_motion(pose, pd, pdd)
            mine = pose_frame_motion(geom.planar, pose, pd, pdd)[:3]
            ok = all(np.allclose(a[body], b, rtol=1e-7, atol=1e-7) for a, b in
                     zip((motion.rotations, motion.angular_velocity, motion.angular_acceleration), mine))
        self._pose_frame_check = (geom, ok)
        return ok

    def _origin_columns(self, geom, pose):
        """The pose columns of the platform origin's translation if `geom`'s body frames follow
        the convention `_ideal_arrays_spatial` relies on, else None (checked once per geometry,
        at `pose` with fixed generic rates and accelerations that move every body)."""
        if self._origin_check is not None and self._origin_check[0] is geom:
            return self._origin_check[1]
        names = [c.name for c in geom.pose_coordinates]
        columns = [names.index(n) for n in ("x", "y", "z")] if {"x", "y", "z"} <= set(names) else None
        roles = [body.role for body in geom.bodies]
        if columns is not None and all(roles[k] in ("leg", "platform") and (roles[k] == "platform") == on_platform
                                       for k, on_platform in zip(self._bodies, self._on_platform) if k >= 0):
            n = len(names)
            pd = np.linspace(0.3, -0.2, n)
            pdd = np.linspace(-0.7, 0.5, n)
            for k in set(self._bodies.tolist()) - {BASE_BODY_INDEX}:
                a_origin = np.asarray(geom.point_motion(pose, pd, pdd, k, np.zeros(3))[2], dtype=float)
                expected = pdd[columns] if roles[k] == "platform" else np.zeros(3)
                if not np.allclose(a_origin, expected, rtol=1e-9, atol=1e-9):
                    columns = None
                    break
        else:
            columns = None
        if columns is not None:  # a slice where contiguous (x, y, z in order): a view, not a copy
            columns = slice(columns[0], columns[0] + 3) if columns == list(range(columns[0], columns[0] + 3)) \
                else np.array(columns, dtype=np.intp)
        self._origin_check = (geom, columns)
        return columns

    def _ideal_arrays_reference(self, state: PlantState, base: BaseMotion | None = None) -> np.ndarray:
        """The reference model per IMU, from the kind's `body_motion` and `point_motion`
        (`base`: (N, K, ...) arrays of the moving base, or None)."""
        out = []
        for j, m in enumerate(self.models):
            b = None if base is None else BaseMotion(*(np.asarray(v)[:, j] for v in (
                base.t_s, base.rpy, base.position_mm, base.rotation, base.omega, base.alpha, base.accel_mm_s2)))
            f_s, w_s = m.ideal(state, b)
            out.append(np.concatenate([np.atleast_2d(f_s), np.atleast_2d(w_s)], axis=-1))
        return np.stack(out)

    def _bias_now(self) -> np.ndarray:
        """(K, 6): every model's current accelerometer and gyro bias; the bank's own copy when
        the models still hold the views it gave them (nobody replaced them since)."""
        if self._bias_last is not None:
            last, views = self._bias_last
            if all(m.errors.accel_bias_mps2 is views[2 * j] and m.errors.gyro_bias_dps is views[2 * j + 1]
                   for j, m in enumerate(self.models)):
                return last
        return np.array([np.concatenate([m.errors.accel_bias_mps2, m.errors.gyro_bias_dps]) for m in self.models])

    def ideal(self, state: PlantState) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per IMU (f_s, w_s), each (N, 3); see `ideal_arrays`."""
        if not self.models:
            return []
        arr = self.ideal_arrays(state)
        return [(arr[j, :, :3], arr[j, :, 3:]) for j in range(len(self.models))]

    def read(self, state: PlantState, dt_s, ideal: np.ndarray | None = None) -> list[np.ndarray]:
        """Raw int16 (N, 6) per IMU, in the rig's IMU order; the same draws as each model's
        `measure` (each model keeps its own generator), computed as one (IMU, N, 6) array.
        `ideal` (K, N, 6): the registers' noise-free content when the caller has it (the
        sensors' filters and read instants, hil.devices.emulator.imu_timing); default
        `ideal_arrays(state)`."""
        models = self.models
        if not models:
            return []
        if ideal is None:
            ideal = self.ideal_arrays(state)
        count = ideal.shape[1]
        k = len(models)
        dts = np.asarray(dt_s, dtype=float)
        if dts.shape != (count,):
            dts = np.broadcast_to(dts, (count,))
        sqrt_dt = np.sqrt(np.maximum(dts, 0.0))[None, :, None]
        # per-model generators, drawn in `measure`'s order: the bias steps, then the white noise
        draws = np.empty((k, 2, count, 6))
        for j, model in enumerate(models):
            model._rng.standard_normal(out=draws[j])
        steps, white = draws[:, 0], draws[:, 1]
        bias = self._bias_now()[:, None, :] + np.cumsum(steps * sqrt_dt * self._drift, axis=1)
        last = bias[:, -1].copy()
        views = []
        for j, model in enumerate(models):
            model.errors.accel_bias_mps2 = a = last[j, :3]
            model.errors.gyro_bias_dps = g = last[j, 3:]
            views += (a, g)
        self._bias_last = (last, views)
        v = np.abs(np.atleast_2d(state.length_rate_mm_s)) / self._vmax  # (N, 3)
        n_act = v.shape[1]
        frac = np.empty((count, n_act + 1))
        frac[:, :n_act] = v
        # np.mean's own steps (sum, then divide by the count), without its Python overhead
        frac[:, n_act] = np.sqrt(np.add.reduce(v * v, axis=1) / n_act)
        if self._vib_columns is None or self._vib_columns[0] != n_act:
            self._vib_columns = (n_act, np.where(self._vib_own < 0, n_act, np.minimum(self._vib_own, n_act)))
        vib = np.sqrt(frac[:, self._vib_columns[1]]).T[:, :, None]  # (K, N, 1)
        sigma = np.empty((k, count, 6))
        sigma[..., :3] = np.hypot(self._white_a, self._vib_a * vib)
        sigma[..., 3:] = np.hypot(self._white_g, self._vib_g * vib)
        value = ideal * self._scale + bias + sigma * white
        raw = np.rint(value / self._lsb)
        np.maximum(raw, self._bottom, out=raw)
        np.minimum(raw, self._top, out=raw)
        raw = raw.astype(np.int16)
        return list(raw)


def _rigid_acceleration(alpha, omega, r) -> np.ndarray:
    """α × r + ω × (ω × r) over the last axis: `_cross`'s products, each element's in the same
    order. The components as x y z x y (a × b = a[1:4]·b[2:5] − a[2:5]·b[1:4]), so each step is
    one call for the three components."""
    a5, w5, r5 = (np.take(v, _ROWS5, axis=-1) for v in (alpha, omega, r))
    c5 = np.take(w5[..., 1:4] * r5[..., 2:5] - w5[..., 2:5] * r5[..., 1:4], _ROWS5, axis=-1)
    out = a5[..., 1:4] * r5[..., 2:5]
    out -= a5[..., 2:5] * r5[..., 1:4]
    out += w5[..., 1:4] * c5[..., 2:5] - w5[..., 2:5] * c5[..., 1:4]
    return out


_ROWS5 = np.array([0, 1, 2, 0, 1])  # x y z x y
