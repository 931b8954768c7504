"""Direct kinematics of the generalised scheme (dynamics-3rps-3rrs, Fig. 3), the mixin
`DirectKinematicsRS` of `_rs3.ThreeLegRS`: every real solution of eq. (4), Newton-Raphson in the
leg angles, and the orientation-based direct kinematics from the legs' angles and the
platform's roll and pitch. With B_i = a_i + L_i (sin θ_i e_i + cos θ_i e_z) on leg i's plane,
eq. (4)'s distances |B_i − B_j| = |p_i − p_j| are three equations in (θ1, θ2, θ3); the pose
follows from the three joints. Conventions: `_rs3`'s docstring."""

from __future__ import annotations

import math

import numpy as np

from hil.core.kinematics.interface import (
    DK_INCONSISTENT,
    DK_INVALID_INPUT,
    DK_NOT_CONVERGED,
    DK_SINGULAR,
    ForwardResult,
    ForwardSample,
    rpy_of_rotation,
    wrap_angle,
)
from hil.core.kinematics import _rs3_forward_c

N_LEGS = 3
DEFAULT_TOL_MM = 1e-6
_GRID = 720  # θ1 samples of the all-solutions scan (0.5°)
_EZ = np.array([0.0, 0.0, 1.0])


def cross3(a, b):
    """a × b over the last axis (broadcast): np.cross's result at a third of its cost on the
    (samples, legs, 3) arrays of this module."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def _triangle_frame(p0, p1, p2):
    """(..., 3, 3) columns x = (p1 − p0)/|·|, y = z × x, z the triangle's unit normal."""
    x = p1 - p0
    x = x / np.sqrt(np.sum(x * x, axis=-1, keepdims=True))
    z = cross3(p1 - p0, p2 - p0)
    z = z / np.sqrt(np.sum(z * z, axis=-1, keepdims=True))
    return np.stack([x, cross3(z, x), z], axis=-1)



# the C form's geometry blocks by geometry (base and platform joints' bytes): a few per process
_C_GEOMETRY: dict = {}


def _no_solution() -> ForwardResult:
    return ForwardResult(np.full((0, 6), np.nan), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))


class DirectKinematicsRS:
    """The direct kinematics of `ThreeLegRS` (its geometry attributes: base_joints_mm,
    platform_joints_mm, _radial, _axes, _d2; its hooks _lengths_of, leg_angles, complete_pose,
    _legs)."""

    def _joints_of_angles(self, lengths, theta):
        """B_i = a_i + L_i (sin θ_i e_i + cos θ_i e_z) (..., 3, 3)."""
        s, c = np.sin(theta)[..., None], np.cos(theta)[..., None]
        return self.base_joints_mm + np.asarray(lengths)[..., None] * (s * self._radial + c * _EZ)

    def _pose_of_joints(self, B):
        """Pose (..., 6) of the platform whose joints are at B (..., 3, 3): R = F_B F_pᵀ with F
        the frame of a triangle (x along joint 1 → 2, z its normal), exact for congruent
        triangles (what the direct kinematics closes), always a rotation."""
        p = self.platform_joints_mm
        pc = p.mean(axis=0)
        Bc = B.mean(axis=-2)
        R = _triangle_frame(B[..., 0, :], B[..., 1, :], B[..., 2, :]) @ _triangle_frame(p[0], p[1], p[2]).T
        t = Bc - R @ pc
        return np.concatenate([t, rpy_of_rotation(R)], axis=-1)

    def _distance_residuals(self, lengths, theta):
        B = self._joints_of_angles(lengths, theta)
        out = []
        for n, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
            diff = B[..., i, :] - B[..., j, :]
            out.append(np.sum(diff * diff, axis=-1) - self._d2[n])
        return np.stack(out, axis=-1), B

    def _nr_angles(self, lengths, theta, iterations, tol_mm):
        """Newton on F_ij = |B_i − B_j|² − |p_i − p_j|² in θ over the pairs (1, 2), (1, 3),
        (2, 3), in component arithmetic: B_i = a_i + L_i (sin θ_i e_i + cos θ_i e_z) (e_i is
        horizontal), and the 3×3 Jacobian, zero where a pair leaves a leg out, solved by its
        adjugate. The residual is the largest distance error in mm. Returns θ, residual,
        status bits, steps."""
        lengths = np.asarray(lengths, dtype=float)
        theta = np.array(theta, dtype=float)
        shape = theta.shape[:-1]
        L = np.broadcast_to(lengths, theta.shape).reshape(-1, N_LEGS)
        th = [c.copy() for c in theta.reshape(-1, N_LEGS).T]
        Lk = [L[:, k] for k in range(N_LEGS)]
        a, e = self.base_joints_mm, self._radial
        d2 = [float(v) for v in self._d2]
        dist = [math.sqrt(v) for v in d2]
        n = len(L)
        steps = np.zeros(n, dtype=np.int64)
        singular = np.zeros(n, dtype=bool)
        with np.errstate(invalid="ignore", divide="ignore"):
            for it in range(iterations + 1):
                s_, c_ = [np.sin(v) for v in th], [np.cos(v) for v in th]
                ls = [Lk[k] * s_[k] for k in range(N_LEGS)]
                B = [(a[k, 0] + ls[k] * e[k, 0], a[k, 1] + ls[k] * e[k, 1], a[k, 2] + Lk[k] * c_[k]) for k in range(N_LEGS)]
                F, D = [], []
                for m, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
                    d = (B[i][0] - B[j][0], B[i][1] - B[j][1], B[i][2] - B[j][2])
                    F.append(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - d2[m])
                    D.append(d)
                err = np.maximum(np.maximum(np.abs(np.sqrt(np.maximum(F[0] + d2[0], 0)) - dist[0]),
                                            np.abs(np.sqrt(np.maximum(F[1] + d2[1], 0)) - dist[1])),
                                 np.abs(np.sqrt(np.maximum(F[2] + d2[2], 0)) - dist[2]))
                done = err < tol_mm
                active = ~done & np.isfinite(err) & ~singular
                if it == iterations or not active.any():
                    break
                lc = [Lk[k] * c_[k] for k in range(N_LEGS)]
                dB = [(lc[k] * e[k, 0], lc[k] * e[k, 1], -ls[k]) for k in range(N_LEGS)]

                def dot(u, v):
                    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
                # rows: pair (1,2) → (A, Bq, 0), (1,3) → (C, 0, Dq), (2,3) → (0, E, G)
                A, Bq = 2 * dot(D[0], dB[0]), -2 * dot(D[0], dB[1])
                C, Dq = 2 * dot(D[1], dB[0]), -2 * dot(D[1], dB[2])
                E, G = 2 * dot(D[2], dB[1]), -2 * dot(D[2], dB[2])
                det = -A * Dq * E - Bq * C * G
                scale = np.hypot(A, Bq) * np.hypot(C, Dq) * np.hypot(E, G)
                bad = active & ~(np.abs(det) > 1e-12 * scale)
                singular |= bad
                active &= ~bad
                inv = np.where(active, 1.0 / np.where(active, det, 1.0), 0.0)
                step = ((-Dq * E * F[0] - Bq * G * F[1] + Bq * Dq * F[2]) * inv,
                        (-C * G * F[0] + A * G * F[1] - A * Dq * F[2]) * inv,
                        (C * E * F[0] - A * E * F[1] - Bq * C * F[2]) * inv)
                th = [th[k] - step[k] for k in range(N_LEGS)]
                steps += active
        status = np.where(done, 0, DK_NOT_CONVERGED) | np.where(singular & ~done, DK_SINGULAR, 0)
        out = np.stack(th, axis=-1).reshape(shape + (N_LEGS,))
        return out, err.reshape(shape), status.reshape(shape), steps.reshape(shape)

    def forward_nr(self, actuators, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM, *,
                   form: str = "auto") -> ForwardResult:
        """Newton-Raphson on eq. (4) in the leg angles, warm-started at the leg angles of
        `guess` (..., 6); stopped when every platform-side distance is within `tol_mm`.
        Status: DK_INVALID_INPUT (NaN or non-positive lengths, NaN guess; pose NaN),
        DK_SINGULAR (pose NaN), DK_NOT_CONVERGED (last iterate kept with its residual).
        The C form (`_rs3_forward_c.solve_nr`, tested equal) when its library is built and
        `form` is "auto" or "c"; this numpy form when "reference" or not built."""
        if form not in ("auto", "c", "reference"):
            raise ValueError(f"forward_nr: form must be auto, c or reference, got {form!r}")
        return self.forward_nr_lengths(self._lengths_of(np.asarray(actuators, dtype=float)), guess, iterations, tol_mm,
                                       form=form)

    def forward_nr_lengths(self, lengths_mm, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM, *,
                           form: str = "auto") -> ForwardResult:
        """`forward_nr` from the equivalent leg lengths (..., 3) mm (`lengths`' values, what the
        emulated plant integrates) in place of the actuator values: the same iteration without
        the round trip through the kind's actuator values (a 3-RRS's eq. (8) then (1), which
        loses digits where a knee is nearly straight or folded)."""
        if form not in ("auto", "c", "reference"):
            raise ValueError(f"forward_nr: form must be auto, c or reference, got {form!r}")
        L = np.asarray(lengths_mm, dtype=float)
        g = np.asarray(guess, dtype=float)
        shape = L.shape[:-1] if L.shape[:-1] == g.shape[:-1] else np.broadcast_shapes(L.shape[:-1], g.shape[:-1])
        if L.shape[:-1] != shape:
            L = np.broadcast_to(L, shape + (N_LEGS,))
        if g.shape[:-1] != shape:
            g = np.broadcast_to(g, shape + (6,))
        if form != "reference" and _rs3_forward_c.available():
            pose, err, flags, steps = _rs3_forward_c.solve_nr(self._c_geometry(), L, g, int(iterations), tol_mm)
            if not flags.any():  # every sample solved (the emulator's plant, block after block)
                status = np.zeros(flags.shape, dtype=np.int64)
            else:
                status = (np.where(flags & _rs3_forward_c.NR_INVALID, DK_INVALID_INPUT, 0)
                          | np.where(flags & _rs3_forward_c.NR_NOT_CONVERGED, DK_NOT_CONVERGED, 0)
                          | np.where(flags & _rs3_forward_c.NR_SINGULAR, DK_SINGULAR, 0))
            return ForwardResult(pose.reshape(shape + (6,)), err.reshape(shape), status.reshape(shape),
                                 steps.astype(np.int64).reshape(shape))
        with np.errstate(invalid="ignore"):
            invalid = ~(np.all(np.isfinite(L) & (L > 0), axis=-1) & np.all(np.isfinite(g), axis=-1))
        theta0 = np.where(invalid[..., None], 0.0, self.leg_angles(np.where(invalid[..., None], 0.0, g)))
        Lsafe = np.where(invalid[..., None], 1.0, L)
        theta, err, status, steps = self._nr_angles(Lsafe, theta0, int(iterations), tol_mm)
        pose = self._pose_of_joints(self._joints_of_angles(Lsafe, theta))
        lost = invalid | (status & DK_SINGULAR).astype(bool)
        pose = np.where(lost[..., None], np.nan, pose)
        status = np.where(invalid, DK_INVALID_INPUT, status)
        return ForwardResult(pose, np.where(invalid, np.nan, err), status, np.where(invalid, 0, steps))

    def forward_nr_float(self, actuators, guess, iterations: int = 3, tol_mm: float = DEFAULT_TOL_MM) -> ForwardSample:
        """`forward_nr` for one sample (the batch form on a batch of one)."""
        r = self.forward_nr(np.asarray(actuators, dtype=float)[None], np.asarray(guess, dtype=float)[None],
                            iterations, tol_mm)
        return ForwardSample(tuple(float(v) for v in r.pose[0]), float(r.residual[0]), int(r.status[0]),
                             int(r.iterations[0]))

    def _branches(self, L, th1):
        """For leg 1 at angles θ1 (n,): the ratios C/ρ of legs 2 and 3 and their branches
        [(valid, θ+, θ−)] (θ_j = atan2(P, Q) ± acos(C/ρ) solves P sin θ_j + Q cos θ_j = C,
        |B_j − B_1|² = |p_j − p_1|² written in θ_j)."""
        a, e = self.base_joints_mm, self._radial
        B1 = a[0] + L[0] * (np.sin(th1)[:, None] * e[0] + np.cos(th1)[:, None] * _EZ)
        ratios, branches = [], []
        for j, d2 in ((1, self._d2[0]), (2, self._d2[1])):
            w = a[j] - B1
            P, Qz = 2 * L[j] * (w @ e[j]), 2 * L[j] * w[:, 2]
            C = d2 - np.sum(w * w, axis=1) - L[j] ** 2
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = C / np.hypot(P, Qz)
            phi, acos = np.arctan2(P, Qz), np.arccos(np.clip(ratio, -1, 1))
            ratios.append(ratio)
            branches.append((np.abs(ratio) <= 1, phi + acos, phi - acos))
        return ratios, branches

    def _third_distance(self, L, th2, th3):
        """|B_2 − B_3|² − |p_2 − p_3|² for legs 2 and 3 at θ2, θ3 (component arithmetic)."""
        a, e = self.base_joints_mm, self._radial
        s2, s3 = L[1] * np.sin(th2), L[2] * np.sin(th3)
        dx = a[1, 0] - a[2, 0] + s2 * e[1, 0] - s3 * e[2, 0]
        dy = a[1, 1] - a[2, 1] + s2 * e[1, 1] - s3 * e[2, 1]
        dz = a[1, 2] - a[2, 2] + L[1] * np.cos(th2) - L[2] * np.cos(th3)
        return dx * dx + dy * dy + dz * dz - self._d2[2]

    def _turning_points(self, L, legs, inside, outside, ratio_inside, steps: int = 6):
        """θ1 where C/ρ of leg `legs` + 2 (0 or 1 per element) reaches ±1 between `inside`
        (valid) and `outside` (invalid): the end of the branches, where they join. C/ρ is
        smooth across it, so a few secant steps from the bracket reach rounding."""

        def ratio(x):
            r = self._branches(L, x)[0]
            return np.where(legs == 0, r[0], r[1])
        r_out = ratio(outside)
        target = np.sign(r_out)
        x0, f0 = inside, ratio_inside - target
        x1, f1 = outside, r_out - target
        for _ in range(steps):
            with np.errstate(invalid="ignore", divide="ignore"):
                x2 = np.where(f1 != f0, x1 - f1 * (x1 - x0) / (f1 - f0), x1)
            x0, f0 = x1, f1
            x1, f1 = x2, ratio(x2) - target
        return np.where(np.isfinite(x1), x1, inside)

    def forward_all(self, actuators, *, grid: int = _GRID, form: str = "auto") -> ForwardResult:
        """Every real solution of eq. (4) for one set of actuator values (3,): the reference's
        (`forward_all_reference`) scan in C (`_rs3_forward_c`, tested to give the same
        solution set) when its library is built and `form` is "auto" or "c"; the reference
        when `form` is "reference" or the library is not built."""
        if form not in ("auto", "c", "reference"):
            raise ValueError(f"forward_all: form must be auto, c or reference, got {form!r}")
        if form == "reference" or not _rs3_forward_c.available():
            return self.forward_all_reference(actuators, grid=grid)
        L = self._lengths_of(np.asarray(actuators, dtype=float))
        if L.shape != (N_LEGS,) or not np.all(np.isfinite(L)) or not np.all(L > 0):
            return _no_solution()
        found = _rs3_forward_c.solve(self._c_geometry(), L, int(grid))
        if found is None:
            return self.forward_all_reference(actuators, grid=grid)
        _, residual, pose = found
        n = len(pose)
        return ForwardResult(pose, residual, np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))

    @staticmethod
    def forward_all_form() -> str:
        """The form `forward_all` takes by default: "c" when its library is built, else
        "reference" (for benchmarks and reports)."""
        return "c" if _rs3_forward_c.available() else "reference"

    def _c_geometry(self) -> np.ndarray:
        """The C form's geometry block, packed once per geometry (the object is frozen)."""
        key = (self.base_joints_mm.tobytes(), self.platform_joints_mm.tobytes())
        block = _C_GEOMETRY.get(key)
        if block is None:
            p = self.platform_joints_mm
            block = _rs3_forward_c.pack_geometry(self.base_joints_mm, self._radial, self._d2,
                                                 _triangle_frame(p[0], p[1], p[2]), p)
            block.setflags(write=False)
            _C_GEOMETRY[key] = block
        return block

    def _solution_set(self, L, theta, residual) -> ForwardResult:
        """The poses of the solutions' leg angles (n, 3), each with its residual (mm)."""
        if not len(theta):
            return _no_solution()
        pose = self._pose_of_joints(self._joints_of_angles(L, theta))
        n = len(theta)
        return ForwardResult(pose, np.asarray(residual, dtype=float), np.zeros(n, dtype=np.int64),
                             np.zeros(n, dtype=np.int64))

    def forward_all_reference(self, actuators, *, grid: int = _GRID) -> ForwardResult:
        """Every real solution of eq. (4) for one set of actuator values (3,): a scan over θ1
        (for each θ1, θ2 and θ3 are the 0–2 intersections of leg 2's and 3's circles with the
        sphere of radius |p_1 − p_j| about B_1), sign changes of the third distance on each of
        the four branches and at the branches' turning points, each polished by Newton and
        kept when it closes within 1e-6 mm. Mirrored solutions (θ → π − θ) are found as any
        other. An empty result: the legs cannot close (DK_UNREACHABLE)."""
        L = self._lengths_of(np.asarray(actuators, dtype=float))
        if L.shape != (N_LEGS,) or not np.all(np.isfinite(L)) or not np.all(L > 0):
            return ForwardResult(np.full((0, 6), np.nan), np.zeros(0), np.zeros(0, dtype=np.int64),
                                 np.zeros(0, dtype=np.int64))
        th1 = np.linspace(-np.pi, np.pi, grid, endpoint=False)
        nxt, prev = np.roll(np.arange(grid), -1), np.roll(np.arange(grid), 1)
        ratios, branches = self._branches(L, th1)
        both = branches[0][0] & branches[1][0]
        combos = [(s2, s3) for s2 in (1, 2) for s3 in (1, 2)]
        th = np.stack([np.stack([th1, branches[0][s2], branches[1][s3]], axis=-1) for s2, s3 in combos])
        g = self._third_distance(L, th[..., 1], th[..., 2])  # (4, grid), on each branch pair
        cands = []
        for c in range(len(combos)):
            i = np.flatnonzero(both & both[nxt] & (np.sign(g[c]) != np.sign(g[c, nxt])))
            # the secant's zero between the grid points (wrap-aware), Newton's start
            w = (g[c, i] / (g[c, i] - g[c, nxt[i]]))[:, None]
            cands.append(th[c, i] + w * wrap_angle(th[c, nxt[i]] - th[c, i]))
            # Two roots inside one cell (near a tangency) change no sign on the grid: at each
            # local minimum of |g|, the parabola through it and its neighbours gives the pair
            # (in cell units x about the minimum), and Newton starts from both.
            ag = np.abs(g[c])
            k = np.flatnonzero(both & both[nxt] & both[prev] & (ag < ag[nxt]) & (ag < ag[prev]))
            gm, g0, gp = g[c, prev[k]], g[c, k], g[c, nxt[k]]
            qa, qb = (gp + gm - 2 * g0) / 2, (gp - gm) / 2
            disc = qb * qb - 4 * qa * g0
            k_ok = (disc >= 0) & (qa != 0)
            half = (wrap_angle(th[c, nxt[k]] - th[c, prev[k]]) / 2)[k_ok]
            for sign in (1, -1):
                x = ((-qb + sign * np.sqrt(np.maximum(disc, 0))) / np.where(qa != 0, 2 * qa, 1.0))[k_ok]
                cands.append(th[c, k[k_ok]] + x[:, None] * half)
        # Turning points: where leg j's circle stops meeting the sphere about B_1 its two
        # branches join; a root between the last grid point and the turning point shows as a
        # sign change of the third distance between the two, on either branch.
        ends, legs, outside = [], [], []
        for j in range(2):
            for step in (1, -1):
                e = np.flatnonzero(both & ~branches[j][0][nxt if step == 1 else prev])
                ends.append(e)
                legs.append(np.full(len(e), j))
                outside.append(th1[e] + step * 2 * np.pi / grid)
        ends, legs = np.concatenate(ends), np.concatenate(legs)
        if len(ends):
            inside_ratio = np.where(legs == 0, ratios[0][ends], ratios[1][ends])
            turn = self._turning_points(L, legs, th1[ends], np.concatenate(outside), inside_ratio)
            _, tb = self._branches(L, turn)
            at = np.stack([np.stack([turn, tb[0][s2], tb[1][s3]], axis=-1) for s2, s3 in combos])
            g_turn = self._third_distance(L, at[..., 1], at[..., 2])
            other_ok = np.where(legs == 0, tb[1][0], tb[0][0])
            for c in range(len(combos)):
                flip = other_ok & (np.sign(g_turn[c]) != np.sign(g[c, ends]))
                cands.append((at[c, flip] + th[c, ends[flip]]) / 2)
        cands = np.concatenate(cands)
        if not len(cands):
            return ForwardResult(np.full((0, 6), np.nan), np.zeros(0), np.zeros(0, dtype=np.int64),
                                 np.zeros(0, dtype=np.int64))
        theta, err, status, steps = self._nr_angles(L, cands, 30, 1e-10)
        keep = (err < DEFAULT_TOL_MM) & np.all(np.isfinite(theta), axis=-1)
        theta, err = wrap_angle(theta[keep]), err[keep]
        # one per solution: candidates that converged to the same angles (within 1e-7 rad)
        unique, res = [], []
        for k in np.lexsort(theta.T[::-1]):
            if not unique or np.min(np.max(np.abs(wrap_angle(np.array(unique) - theta[k])), axis=1)) > 1e-7:
                unique.append(theta[k])
                res.append(err[k])
        return self._solution_set(L, np.array(unique).reshape(-1, N_LEGS), np.array(res))

    def forward_orientation(self, angles, legs=None, **options) -> ForwardResult:
        """The pose from the legs' θ and the platform's roll and pitch (..., 5): x, y and the
        yaw from the constraints (`complete_pose`, the paper's possibility (1): the yaw is not
        free), then z by least squares over the legs in `legs` (0-based; all when None): the
        platform joint B_i(z) = (x, y, z) + R p_i must lie on leg i's line, whose distance
        from it, (B_i − a_i)·e_i cos θ_i − (B_i − a_i)_z sin θ_i, is linear in z. The residual
        is the largest distance (mm) of a joint from its leg line; DK_SINGULAR where every used
        leg is vertical (z unobservable from angles), DK_INCONSISTENT above
        `inconsistent_mm` (default 1 mm)."""
        ang = np.asarray(angles, dtype=float)
        legs = tuple(range(N_LEGS)) if legs is None else tuple(legs)
        inconsistent_mm = float(options.get("inconsistent_mm", 1.0))
        theta, roll, pitch = ang[..., :N_LEGS], ang[..., N_LEGS], ang[..., N_LEGS + 1]
        invalid = ~np.all(np.isfinite(ang), axis=-1)
        base = self.complete_pose(np.zeros_like(roll), np.where(invalid, 0, roll), np.where(invalid, 0, pitch))
        d, _, _, _ = self._legs(base)
        h = np.sum(d * self._radial, axis=-1)
        s, c = np.sin(theta), np.cos(theta)
        # distance_i(z) = h_i c_i − (d_z,i + z) s_i
        k0 = h * c - d[..., 2] * s
        sel = list(legs)
        ss = np.sum(s[..., sel] ** 2, axis=-1)
        singular = ~(ss > 1e-8)
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.sum(k0[..., sel] * s[..., sel], axis=-1) / ss
        dist = np.abs(k0 - z[..., None] * s)[..., sel]
        resid = np.max(dist, axis=-1)
        pose = base.copy()
        pose[..., 2] = z
        status = np.where(invalid, DK_INVALID_INPUT, np.where(singular, DK_SINGULAR, np.where(
            ~(resid <= inconsistent_mm) | ~np.all(np.isfinite(base), axis=-1), DK_INCONSISTENT, 0)))
        lost = invalid | singular | ~np.all(np.isfinite(pose), axis=-1)
        pose = np.where(lost[..., None], np.nan, pose)
        return ForwardResult(pose, np.where(invalid, np.nan, resid), status, np.zeros(status.shape, dtype=np.int64))


    # --- one sample, for the streaming estimator ----------------------------------------------

    def forward_orientation_float(self, angles, legs=None, **options):
        """`forward_orientation` of one sample, (pose tuple, residual mm, status): the array form
        on a single row (its closed form costs a few dozen array operations; no separate
        plain-float arithmetic to keep equal)."""
        r = self.forward_orientation(np.asarray([float(v) for v in angles]), legs, **options)
        return tuple(float(v) for v in r.pose), float(r.residual), int(r.status)

    def lengths_float(self, pose):
        """`lengths` of one pose (n_pose,), a tuple; NaN in, NaN out."""
        return tuple(float(v) for v in self.leg_lengths(np.asarray([float(v) for v in pose])))

    def lengths(self, pose) -> np.ndarray:
        """The equivalent leg lengths |A_i B_i| (..., 3) mm of poses (..., 6): what the rig's
        [[actuators]] records describe (a 3-RPS's leg lengths; a 3-RRS's equivalent legs, whose
        span the rig loader checks against eq. (1) at the servo range), so the bench's length
        channels (setpoints, potentiometers, truth) carry them; `actuators_from_lengths` gives
        the kind's actuator values back."""
        return self.leg_lengths(pose)

    def actuators_from_lengths(self, lengths_mm) -> np.ndarray:
        """The kind's actuator values (mm or rad) of equivalent leg lengths (..., 3)."""
        return self.actuator_values(lengths_mm)

    def length_jacobian(self, pose) -> np.ndarray:
        """d(equivalent leg lengths) / d(pose) (..., 3, 6)."""
        return self._rows(pose)[0]
