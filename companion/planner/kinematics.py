"""From decision vectors to trajectories: reference path, speed profile, inverse dynamics.

Everything is vectorised over a batch of B candidates and N nodes. The decision vector of
one candidate is ``[tau_f, J0 (3), Jf (3), h (harmonics x 3)]``: the virtual arc length, the
initial and final third derivatives of the path with respect to s (``jerk * tau_f^3``, the
paper's free jerks, scaled so that they stay well conditioned) and the amplitudes of the
extra harmonics.

The speed along the path rides the limits (planner.md): at each node the greatest ground
speed that the surge, sway and yaw-rate limits allow, then the surge-acceleration limit
imposed forward and backward in one closed form (the lower envelope of cones
``V^2 <= cap_j^2 + 2 a |S - S_j|``), so that between nodes ``V^2`` is linear in the arc length.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from companion.geometry import ned_to_body
from companion.planner.problem import DockingProblem
from companion.planner.reference import ReferenceBasis

MIN_SPEED_MPS = 0.05
REPAIR_PASSES = 4
REPAIR_GAIN = 1.05
MIN_ACCEL_FRACTION = 0.1


@dataclass(frozen=True, slots=True)
class ProfileMargins:
    """The fractions of the surge (and sway), heading-rate and surge-acceleration limits
    that the speed profile aims at."""

    speed: float
    rate: float
    accel: float


# The search aims a little inside the limits, so that the dense check (at the true limits)
# passes despite the profile's approximations (course rate for heading rate under current,
# ground speed for surge). The dense check of a candidate times its path at the limits
# themselves (``LIMIT_PROFILE``) first, and falls back to this timing when that one breaks
# a limit.
SEARCH_PROFILE = ProfileMargins(speed=0.998, rate=0.98, accel=0.98)
LIMIT_PROFILE = ProfileMargins(speed=1.0, rate=1.0, accel=1.0)


Components = tuple[np.ndarray, np.ndarray, np.ndarray]  # the n, e, d parts of vectors


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product of component-major vectors (3, B, N), shape (B, N). Summed in the order
    ``einsum`` sums three terms, (x + z) + y, which this replaced: the same bits."""
    return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]


def n_params(harmonics: int) -> int:
    return 7 + 3 * harmonics


@dataclass(frozen=True)
class Kinematics:
    """A batch of trajectories at the nodes. Shapes: (B, N) or (B, N, 3); ``t_s`` (B, N).

    The heading ``yaw`` is computed on first use (the search never needs the angle, only
    its rate and the body velocities): ``yaw_given`` when the heading is prescribed
    (quintic), else the direction of the water-relative velocity ``water``, unwrapped."""

    position: np.ndarray
    velocity: np.ndarray
    accel: np.ndarray
    speed: np.ndarray
    arc_m: np.ndarray
    t_s: np.ndarray
    pitch: np.ndarray
    yaw_rate: np.ndarray
    body: np.ndarray
    surge_accel: np.ndarray  # (B, N - 1), per segment
    turn_per_m: np.ndarray  # heading change per metre of path (rad/m), (B, N)
    water: np.ndarray  # ground velocity minus the current, (B, N, 3)
    yaw_given: np.ndarray | None = None

    @property
    def flight_time_s(self) -> np.ndarray:
        return self.t_s[:, -1]

    @cached_property
    def yaw(self) -> np.ndarray:
        return self.yaw_given if self.yaw_given is not None else zero_sway_yaw(self.water)


def boundary_vectors(problem: DockingProblem, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boundary vectors (B, 8, 3) and harmonic amplitudes (B, H, 3) from theta (B, P)."""
    tau = theta[:, 0]
    b = np.empty((theta.shape[0], 8, 3))
    zero = np.zeros(3)
    v0, vf = problem.start_velocity, problem.end_velocity
    b[:, 0] = problem.start_position
    b[:, 1] = tau[:, None] * v0
    # start acceleration: zero unless known (planner.md); its along-track part is the
    # speed profile's, so only the curvature is fixed
    b[:, 2] = (tau * tau)[:, None] * problem.start_turn_accel
    b[:, 3] = theta[:, 1:4]
    b[:, 4] = problem.end_position
    b[:, 5] = tau[:, None] * vf
    b[:, 6] = zero
    b[:, 7] = theta[:, 4:7]
    h = theta[:, 7:].reshape(theta.shape[0], -1, 3)
    return b, h


def path_derivatives(basis: ReferenceBasis, b: np.ndarray, h: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Path and its first two s-derivatives, component-major: each shape (3, B, N), each
    component a contiguous (B, N) array."""
    coef = np.concatenate([b, h], axis=1) if h.shape[1] else b
    rows = np.ascontiguousarray(coef.transpose(2, 0, 1)).reshape(-1, coef.shape[1])  # (3 B, K)
    shape = (3, coef.shape[0], basis.s.size)
    p, ps, pss = ((rows @ basis.stacked_t[order]).reshape(shape) for order in range(3))
    return p, ps, pss


def _speed_caps(problem: DockingProblem, g: _Geometry, profile: ProfileMargins
                ) -> np.ndarray:
    """Greatest ground speed at each node (B, N) from the speed and rate limits. (The
    surge minimum is not a cap: the search's penalty keeps to it.)"""
    lim = problem.limits
    c = problem.current_ned_mps
    # node-major and contiguous, as the product has always been taken (BLAS rounds a
    # strided operand differently)
    tc = np.ascontiguousarray(g.tangent.transpose(1, 2, 0)) @ c
    cc = float(c @ c)
    umax = lim.surge_max_mps * profile.speed
    hi = tc + np.sqrt(np.maximum(umax * umax - cc + tc * tc, 0.0))
    rate_cap = lim.yaw_rate_max_rad_s * profile.rate / np.maximum(np.abs(g.yaw_per_m), 1e-9)
    hi = np.minimum(hi, rate_cap)
    if g.yaw_quintic is not None:  # quintic heading: sway v = V a - b must stay within it
        sy, cy = np.sin(g.yaw_quintic), np.cos(g.yaw_quintic)
        a = -sy * g.tangent[0] + cy * g.tangent[1]
        bb = -sy * c[0] + cy * c[1]
        vmax = lim.sway_max_mps * profile.speed
        safe_a = np.where(np.abs(a) < 1e-9, 1e-9, a)
        hi_s = np.maximum((bb - vmax) / safe_a, (bb + vmax) / safe_a)
        hi = np.minimum(hi, np.where(np.abs(a) < 1e-9, np.inf, hi_s))
    return np.maximum(hi, MIN_SPEED_MPS)


def speed_profile(arc_m: np.ndarray, cap_mps: np.ndarray, v_start: float, v_end: float,
                  accel_mps2: np.ndarray) -> np.ndarray:
    """Ground speed at the nodes (B, N): the greatest profile under the caps (B, N) whose
    ``dV^2/dS`` on each segment stays within ``2 accel_mps2`` (B, N - 1), starting at
    ``v_start`` and ending at ``v_end``. Closed form: with ``A`` the cumulative sum of
    ``2 a dS``, forward ``V^2 = A + cummin(cap^2 - A)`` and backward likewise."""
    cap2 = cap_mps * cap_mps
    cap2[:, 0] = v_start * v_start
    cap2[:, -1] = v_end * v_end
    budget = np.zeros(arc_m.shape)
    np.add.accumulate(2.0 * accel_mps2 * (arc_m[:, 1:] - arc_m[:, :-1]), axis=1,
                      out=budget[:, 1:])
    fwd = budget + np.minimum.accumulate(cap2 - budget, axis=1)
    bwd = -budget + np.minimum.accumulate((cap2 + budget)[:, ::-1], axis=1)[:, ::-1]
    v2 = np.minimum(fwd, bwd)
    v2[:, 0] = v_start * v_start
    v2[:, -1] = v_end * v_end
    return np.sqrt(np.maximum(v2, MIN_SPEED_MPS**2))


@dataclass(frozen=True)
class _Geometry:
    """A batch of paths: ``position`` (B, N, 3); the unit tangent and the curvature vector
    dT/dS component-major, (3, B, N); arc length, heading rate per metre (B, N)."""

    position: np.ndarray
    tangent: np.ndarray
    kappa: np.ndarray
    arc: np.ndarray
    yaw_quintic: np.ndarray | None
    yaw_per_m: np.ndarray


def _geometry(problem: DockingProblem, basis: ReferenceBasis, theta: np.ndarray) -> _Geometry:
    # component-major (3, B, N) inside: a component is then a contiguous (B, N) array, and
    # numpy's operations on those cost a third of those on every third element of (B, N, 3)
    b, h = boundary_vectors(problem, theta)
    p, ps, pss = path_derivatives(basis, b, h)
    ds = basis.ds
    speed_s = np.maximum(np.sqrt(_dot(ps, ps)), 1e-9)
    tangent = ps / speed_s
    arc = np.zeros(speed_s.shape)
    # running sums by np.add.accumulate: np.cumsum's, without its dispatch
    np.add.accumulate(0.5 * (speed_s[:, 1:] + speed_s[:, :-1]) * ds, axis=1, out=arc[:, 1:])
    kappa = (pss - _dot(pss, tangent) * tangent) / speed_s ** 2  # curvature vector dT/dS
    yaw_q = None
    if problem.options.heading == "quintic":
        hb = np.zeros((theta.shape[0], 6))
        hb[:, 0] = problem.start.yaw_rad
        hb[:, 1] = problem.start.yaw_rate_rad_s * theta[:, 0]
        hb[:, 3] = problem.end_yaw_unwrapped
        yaw_q = hb @ basis.Q[0].T
        yaw_per_m = (hb @ basis.Q[1].T) / speed_s
    else:  # course rate per metre: the heading rate per unit speed without current
        t0, t1 = tangent[0], tangent[1]
        th2 = t0 ** 2 + t1 ** 2
        yaw_per_m = (t0 * kappa[1] - t1 * kappa[0]) / np.maximum(th2, 1e-6)
    position = np.ascontiguousarray(p.transpose(1, 2, 0))
    return _Geometry(position, tangent, kappa, arc, yaw_q, yaw_per_m)


def zero_sway_yaw(water: np.ndarray) -> np.ndarray:
    """Heading of the water-relative velocity (..., 3), unwrapped along the last axis of
    the result."""
    yaw = np.arctan2(water[..., 1], water[..., 0])
    return np.unwrap(yaw, axis=-1) if yaw.ndim else yaw


def _flight_path_pitch(vn: np.ndarray, ve: np.ndarray, vd: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pitch = flight-path angle of the ground velocity (eq. 14), from its components, and
    its cosine and sine (1 and 0 where the vehicle is still)."""
    vh = np.hypot(vn, ve)
    pitch = np.arctan2(-vd, vh)
    norm = np.sqrt(vh * vh + vd * vd)
    if norm.size and norm.min() > 0.0:  # the usual case: no sample at rest
        return pitch, vh / norm, -vd / norm
    still = norm <= 0.0
    safe = np.where(still, 1.0, norm)
    return pitch, np.where(still, 1.0, vh / safe), np.where(still, 0.0, -vd / safe)


def _zero_sway_rates(velocity: Components, accel: Components, water: Components,
                     body: Components) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and yaw rate with the heading along the water-relative velocity, and the body
    velocities written into ``body`` (u, v, w), all from components, without forming the
    heading angle: ``cos(yaw) |w_h| = w_n`` and ``sin(yaw) |w_h| = w_e``, so
    ``[u, v, w] = [cp |w_h| - sp w_d, 0, sp |w_h| + cp w_d]``."""
    pitch, cp, sp = _flight_path_pitch(*velocity)
    wn, we, wd = water
    wh2 = wn * wn + we * we
    yaw_rate = (wn * accel[1] - we * accel[0]) / np.maximum(wh2, 1e-9)
    wh = np.sqrt(wh2)
    np.subtract(cp * wh, sp * wd, out=body[0])
    np.multiply(0.0, wh, out=body[1])  # a NaN stays one
    np.add(sp * wh, cp * wd, out=body[2])
    return pitch, yaw_rate


def _split(x: np.ndarray) -> Components:
    """The components of vectors (..., 3)."""
    return x[..., 0], x[..., 1], x[..., 2]


def inverse_dynamics(velocity: np.ndarray, accel: np.ndarray, current: np.ndarray,
                     yaw: np.ndarray | None = None, yaw_rate: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Attitude and body velocities from the ground motion (paper eq. 1, 14-16).

    ``velocity`` and ``accel`` are ground velocity and acceleration, shape (..., 3);
    ``current`` shape (3,). Pitch is the flight-path angle of the ground velocity (eq. 14).
    With ``yaw`` (and ``yaw_rate``) given, the heading is that (the paper's quintic);
    otherwise the heading is the direction of the water-relative velocity (zero sway) and
    its rate follows from the acceleration. Returns yaw, pitch, yaw rate (shape (...)) and
    the body velocities through the water ``[u, v, w] = R^T (p_dot - c)`` (shape (..., 3)).
    """
    water = velocity - current
    if yaw is None:
        body = np.empty(water.shape)
        pitch, rate = _zero_sway_rates(_split(velocity), _split(accel), _split(water),
                                       _split(body))
        return zero_sway_yaw(water), pitch, rate, body
    if yaw_rate is None:
        raise ValueError("a given heading needs its rate")
    pitch = _flight_path_pitch(*_split(velocity))[0]
    return yaw, pitch, yaw_rate, ned_to_body(yaw, pitch, water)


def _timed(problem: DockingProblem, g: _Geometry, speed: np.ndarray) -> Kinematics:
    """Time, derivatives, heading and body velocities of a path with a speed profile."""
    c = problem.current_ned_mps
    darc = g.arc[:, 1:] - g.arc[:, :-1]
    dt = 2.0 * darc / (speed[:, 1:] + speed[:, :-1])
    t = np.zeros(speed.shape)
    np.add.accumulate(dt, axis=1, out=t[:, 1:])
    # tangential acceleration V dV/dS = 0.5 dV^2/dS, per segment, averaged onto the nodes
    v2 = speed * speed
    seg = 0.5 * (v2[:, 1:] - v2[:, :-1]) / np.maximum(darc, 1e-12)
    a_tan = np.empty(speed.shape)
    a_tan[:, 0], a_tan[:, -1] = seg[:, 0], seg[:, -1]
    a_tan[:, 1:-1] = 0.5 * (seg[:, 1:] + seg[:, :-1])
    # component-major (3, B, N); the Kinematics holds (B, N, 3) views of them
    velocity = speed * g.tangent
    accel = a_tan * g.tangent + v2 * g.kappa
    water = velocity - c[:, None, None]
    if g.yaw_quintic is None:
        body_c = np.empty(water.shape)
        pitch, yaw_rate = _zero_sway_rates(
            (velocity[0], velocity[1], velocity[2]), (accel[0], accel[1], accel[2]),
            (water[0], water[1], water[2]), (body_c[0], body_c[1], body_c[2]))
        body = body_c.transpose(1, 2, 0)
    else:
        pitch = _flight_path_pitch(velocity[0], velocity[1], velocity[2])[0]
        yaw_rate = speed * g.yaw_per_m
        body = ned_to_body(g.yaw_quintic, pitch, water.transpose(1, 2, 0))
    u = body[..., 0]
    surge_accel = (u[:, 1:] - u[:, :-1]) / np.maximum(dt, 1e-9)
    return Kinematics(position=g.position, velocity=velocity.transpose(1, 2, 0),
                      accel=accel.transpose(1, 2, 0), speed=speed, arc_m=g.arc, t_s=t,
                      pitch=pitch, yaw_rate=yaw_rate, body=body, surge_accel=surge_accel,
                      turn_per_m=g.yaw_per_m, water=water.transpose(1, 2, 0),
                      yaw_given=g.yaw_quintic)


def _accel_budget(problem: DockingProblem, g: _Geometry, cap: np.ndarray, acc_lim: float,
                  rate_lim: float) -> np.ndarray:
    """Tangential acceleration allowed on each segment (B, N - 1).

    In a current the surge rate and the heading rate have a part driven by the turn alone
    (``V^2 kappa`` seen from the water-relative velocity ``w``) and a part driven by the
    tangential acceleration ``a_t``: ``du/dt = (a_t (w.T) + V^2 (w.kappa)) / |w|`` and
    ``r = (a_t (w x T) + V^2 (w x kappa)) / |w_h|^2``. Bounding the turn part at the cap speed
    (the most the profile will ever fly) leaves this budget for ``a_t``.
    """
    c = problem.current_ned_mps
    w = cap * g.tangent - c[:, None, None]  # (3, B, N)
    w0, w1 = w[0], w[1]
    wn = np.maximum(np.sqrt(_dot(w, w)), 1e-6)
    wh2 = np.maximum(w0 ** 2 + w1 ** 2, 1e-6)
    v2 = cap * cap
    du_turn = v2 * np.abs(_dot(w, g.kappa)) / wn
    du_gain = np.abs(_dot(w, g.tangent)) / wn
    cross_t = np.abs(w0 * g.tangent[1] - w1 * g.tangent[0]) / wh2
    a_surge = (acc_lim - du_turn) / np.maximum(du_gain, 1e-6)
    a_rate = np.where(cross_t > 1e-9, 0.5 * rate_lim / np.maximum(cross_t, 1e-9), np.inf)
    # np.clip, in two ufuncs (clip's dispatch costs as much as the rest of a line here)
    a_node = np.minimum(np.maximum(np.minimum(a_surge, a_rate), MIN_ACCEL_FRACTION * acc_lim),
                        acc_lim)
    return np.minimum(a_node[:, 1:], a_node[:, :-1])


def evaluate(problem: DockingProblem, basis: ReferenceBasis, theta: np.ndarray,
             repair_passes: int = REPAIR_PASSES, profile: ProfileMargins = SEARCH_PROFILE
             ) -> Kinematics:
    """Trajectories of a batch of decision vectors ``theta`` (B, P) at the basis' nodes.

    The speed profile is computed from the caps, then repaired a few times where the exact
    heading rate or surge acceleration (with the current) exceeds its profile limit: the
    speed cap and the acceleration budget are lowered there and the profile recomputed.
    ``profile`` sets how close to each limit the profile aims.
    """
    theta = np.asarray(theta)
    if theta.ndim != 2:
        theta = np.atleast_2d(theta)
    g = _geometry(problem, basis, theta)
    cap = _speed_caps(problem, g, profile)
    v_start, v_end = problem.start_speed_mps, problem.entry_speed_mps
    lim = problem.limits
    rate_lim = lim.yaw_rate_max_rad_s * profile.rate
    acc_lim = lim.accel_max_mps2 * profile.accel
    accel = _accel_budget(problem, g, cap, acc_lim, rate_lim)
    kin = _timed(problem, g, speed_profile(g.arc, cap, v_start, v_end, accel))
    for _ in range(repair_passes):
        r_ratio = np.abs(kin.yaw_rate) / rate_lim
        a_ratio = np.abs(kin.surge_accel) / acc_lim
        if r_ratio.max() <= 1.0 and a_ratio.max() <= 1.0:
            break
        cap = np.where(r_ratio > 1.0,
                       np.minimum(cap, kin.speed / np.maximum(r_ratio, 1.0)), cap)
        seg_ratio = np.maximum(np.maximum(r_ratio[:, 1:], r_ratio[:, :-1]), a_ratio)
        accel = np.where(seg_ratio > 1.0, accel / (seg_ratio * REPAIR_GAIN), accel)
        kin = _timed(problem, g, speed_profile(g.arc, cap, v_start, v_end, accel))
    return kin
