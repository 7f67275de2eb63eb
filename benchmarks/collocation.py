"""The optimality reference: a minimum-time direct multiple-shooting solution of the docking
problem with CasADi + IPOPT (an optional extra: ``pip install '.[bench]'``).

Model (planner.md, eq. 1), states ``x = [n, e, d, psi, theta, u]``, controls
``U = [r, q, a, v, w]`` held constant on each of the ``intervals`` shooting intervals of
length ``T / intervals`` (``T`` free), integrated by RK4 with ``substeps`` steps::

    p_dot = R(psi, theta) [u, v, w] + c,   psi_dot = r,   theta_dot = q,   u_dot = a

Constraints, at every shooting node: depth limits, ``surge_min <= u <= surge_max``,
``|v| <= sway_max``, ``|w| <= heave_max``, ``|theta| <= pitch_max``, ``|r| <= yaw_rate_max``,
``|a| <= accel_max`` (the surge acceleration), and outside every no-fly sphere grown by the
hull radius and the safety margin (the radii of :class:`DockingProblem`). The pitch rate
``q`` has no limit in the IDVD problem; here it is bounded by ``PITCH_RATE_MAX`` (generous,
for conditioning only).

Variants (``VARIANTS``):

- ``matched``: the IDVD problem's constraints and boundary conditions. Start: position,
  heading, pitch, surge ``u0``, ``v = w = 0`` (the start ground velocity is
  ``R [u0, 0, 0] + c``). Dock: position, heading ``psi_dock`` (unwrapped the short way),
  pitch ``theta_dock``, ``u = u_dock`` and ``v = w = 0`` on the last interval. The approach
  cone is imposed on the nodes from the first within ``approach_length`` of the mouth at
  the initial guess to the end, and the nodes before those are held outside that distance
  (so the path enters the ball at that node: a restriction against the true optimum,
  which may enter a node earlier or later; between nodes a path may cut the cone a little,
  reported as ``cone`` by :func:`check_solution`).
  Not imposed (the reference is slightly *less* constrained than IDVD, so its optimum stays
  a lower bound): zero ground acceleration at both ends, and IDVD's representation (pitch =
  flight-path angle, zero-sway heading).
- ``loose``: heading and pitch at the dock free, sway and heave free on the last interval
  too (so the dock's ground velocity is free), no approach cone, sway and heave within
  ``LOOSE_FACTOR`` times their limits; the other limits, the zones, the start state and
  the dock position and surge as ``matched``. (planner.md's recorded 45.8 s is
  ``matched``'s optimum, not this one's.)
- ``body-axis``: ``matched`` with sway and heave held at zero: the vehicle moves through the
  water along its body axis, as a torpedo AUV does. With independent bounds on ``u``, ``v``
  and ``w`` the ``matched`` optimum flies sway and heave at their limits for extra speed
  through the water (``|[u, v, w]|`` up to ``sqrt(surge_max^2 + sway_max^2 +
  heave_max^2)``); this variant is the optimum without that. IDVD's default ``zero-sway``
  plans come close to this motion but not exactly: their sway is zero, and their heave is
  what pitch = the *ground* flight-path angle leaves in a current (at most 0.045 m/s on the
  paper plan). So it is not strictly a lower bound on them; the gap to it is, to that
  approximation, the part of the ``matched`` gap that the path and the speed profile
  leave.
- ``idvd-kinematics``: ``matched`` with the default IDVD planner's own kinematic rule
  (planner.md, inverse dynamics): zero sway (the heading along the water-relative
  velocity) and pitch = the flight-path angle of the *ground* velocity, imposed at the
  first node of every interval but the first and the last (those have ``v = w = 0`` as in
  ``matched``, which in a current leaves the ground's flight-path angle a little off the
  pitch); heave is free within its limit, as much as the rule leaves. Between the nodes
  the pitch drifts from the rule (:func:`check_solution` reports it as
  ``pitch_rule_between_nodes``, in m/s: 0.045 on the paper solve at 80 intervals, about
  1 deg). A ``zero-sway`` IDVD plan keeps the rule everywhere, and its path functions,
  speed profile, zero end accelerations and margins besides; the reference is held to
  piecewise-constant controls and to ``v = w = 0`` on its end intervals. So this optimum is
  the closest reference to the planner's kinematics, not a proven lower bound on its
  plans.

:func:`check_solution` re-integrates the solution densely and returns the worst violation
of every constraint, so that a test can confirm the solution obeys its own constraints.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from companion.planner.constraints import cone_violation
from companion.planner.problem import DockingProblem
from companion.planner.result import Trajectory
from companion.planner.route import initial_route, resample_polyline

VARIANTS = ("matched", "loose", "body-axis", "idvd-kinematics")
# IDVD has no pitch-rate limit; this one is for the conditioning of the solve only. At 30
# deg/s it bound on 1-2 intervals of every paper solve (0.03-0.3 % of the optimum)
PITCH_RATE_MAX = math.radians(120.0)
LOOSE_FACTOR = 2.0
# the nodes before the cone's are held this much outside approach_length: on it, IPOPT left
# one there (the limit active), which the planner's check counts as within it
BALL_MARGIN_M = 0.01
# shooting intervals: the coarsest mesh whose optimum is within 0.1 % of the next finer one's
# and whose paths cut the approach cone between nodes by less than the mouth's clearance
# (0.5 m). At 80 the suite's paths cut it by up to 1.58 m (matched) and 1.28 m
# (idvd-kinematics); at 160 by 0.27 and 0.39 m; the paper optimum moved 0.11 % and 0.02 %
# from 80 to 160, 0.03 % and 0.01 % from 160 to 240 (``bench_optimality --mesh``)
INTERVALS = 160
PRINT_LEVEL = 0
STATE_NAMES = ("n", "e", "d", "yaw", "pitch", "surge")
CONTROL_NAMES = ("yaw_rate", "pitch_rate", "surge_accel", "sway", "heave")


@dataclass(frozen=True)
class CollocationResult:
    """A minimum-time solution. ``states`` (intervals + 1, 6), ``controls`` (intervals, 5)."""

    variant: str
    success: bool
    return_status: str
    flight_time_s: float
    t_s: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    solve_time_s: float
    build_time_s: float
    iterations: int
    substeps: int
    cone_nodes: tuple[int, ...] = ()
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def position_ned_m(self) -> np.ndarray:
        return self.states[:, :3]


def _rhs(ca, x, u, current: np.ndarray):
    """Time derivative of the state (CasADi expressions)."""
    psi, th, su = x[3], x[4], x[5]
    r, q, a, v, w = u[0], u[1], u[2], u[3], u[4]
    cy, sy, cp, sp = ca.cos(psi), ca.sin(psi), ca.cos(th), ca.sin(th)
    n_dot = cy * cp * su - sy * v + cy * sp * w + current[0]
    e_dot = sy * cp * su + cy * v + sy * sp * w + current[1]
    d_dot = -sp * su + cp * w + current[2]
    return ca.vertcat(n_dot, e_dot, d_dot, r, q, a)


def _rhs_np(x: np.ndarray, u: np.ndarray, current: np.ndarray) -> np.ndarray:
    psi, th, su = x[..., 3], x[..., 4], x[..., 5]
    r, q, a, v, w = (u[..., k] for k in range(5))
    cy, sy, cp, sp = np.cos(psi), np.sin(psi), np.cos(th), np.sin(th)
    return np.stack([cy * cp * su - sy * v + cy * sp * w + current[0],
                     sy * cp * su + cy * v + sy * sp * w + current[1],
                     -sp * su + cp * w + current[2], r, q, a], axis=-1)


def _rk4_np(x: np.ndarray, u: np.ndarray, h: float, current: np.ndarray) -> np.ndarray:
    k1 = _rhs_np(x, u, current)
    k2 = _rhs_np(x + 0.5 * h * k1, u, current)
    k3 = _rhs_np(x + 0.5 * h * k2, u, current)
    k4 = _rhs_np(x + h * k3, u, current)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _guess_from_trajectory(problem: DockingProblem, traj: Trajectory, intervals: int
                           ) -> tuple[float, np.ndarray, np.ndarray]:
    t_end = traj.duration_s
    t = np.linspace(0.0, t_end, intervals + 1)
    states = np.column_stack(
        [np.interp(t, traj.t_s, traj.position_ned_m[:, k]) for k in range(3)]
        + [np.interp(t, traj.t_s, np.unwrap(traj.yaw_rad)),
           np.interp(t, traj.t_s, traj.pitch_rad),
           np.interp(t, traj.t_s, traj.body_velocity_mps[:, 0])])
    dt = t_end / intervals
    tm = 0.5 * (t[1:] + t[:-1])
    controls = np.column_stack([
        np.diff(states[:, 3]) / dt, np.diff(states[:, 4]) / dt, np.diff(states[:, 5]) / dt,
        np.interp(tm, traj.t_s, traj.body_velocity_mps[:, 1]),
        np.interp(tm, traj.t_s, traj.body_velocity_mps[:, 2])])
    return t_end, states, controls


def _guess_route(problem: DockingProblem, intervals: int
                 ) -> tuple[float, np.ndarray, np.ndarray]:
    """The planner's coarse route around the zones (no IDVD solve), flown at the mean of
    the surge limits through the water, heading along the water-relative velocity."""
    lim = problem.limits
    pos, _ = resample_polyline(initial_route(problem), intervals + 1)
    seg = np.diff(pos, axis=0)
    length = np.linalg.norm(seg, axis=1)
    tangent = seg / np.maximum(length, 1e-9)[:, None]
    surge = 0.5 * (lim.surge_min_mps + lim.surge_max_mps)
    c = problem.current_ned_mps
    tc = tangent @ c
    ground = tc + np.sqrt(np.maximum(surge**2 - float(c @ c) + tc**2, 0.01))
    t_end = float(np.sum(length / ground))
    water = ground[:, None] * tangent - c
    yaw_mid = np.unwrap(np.arctan2(water[:, 1], water[:, 0]))
    yaw_mid += 2.0 * math.pi * round((problem.start.yaw_rad - yaw_mid[0]) / (2.0 * math.pi))
    yaw = np.concatenate([[problem.start.yaw_rad], 0.5 * (yaw_mid[1:] + yaw_mid[:-1]),
                          [yaw_mid[-1]]])
    pitch = np.concatenate([[problem.start.pitch_rad],
                            np.clip(np.arctan2(-tangent[1:, 2],
                                               np.hypot(tangent[1:, 0], tangent[1:, 1])),
                                    -lim.pitch_max_rad, lim.pitch_max_rad),
                            [problem.dock.pitch_rad]])[: intervals + 1]
    states = np.column_stack([pos, yaw, pitch, np.full(intervals + 1, surge)])
    states[0, 5] = _start_surge(problem)
    states[-1, 5] = problem.dock.approach_speed_mps
    dt = t_end / intervals
    controls = np.zeros((intervals, 5))
    controls[:, 0] = np.clip(np.diff(yaw) / dt, -lim.yaw_rate_max_rad_s, lim.yaw_rate_max_rad_s)
    controls[:, 1] = np.diff(pitch) / dt
    controls[:, 2] = np.clip(np.diff(states[:, 5]) / dt, -lim.accel_max_mps2, lim.accel_max_mps2)
    return t_end, states, controls


def _start_surge(problem: DockingProblem) -> float:
    """Surge at the start: the start ground velocity minus the current, along the body x."""
    s = problem.start
    water = problem.start_velocity - problem.current_ned_mps
    cy, sy = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
    cp, sp = math.cos(s.pitch_rad), math.sin(s.pitch_rad)
    return float(cy * cp * water[0] + sy * cp * water[1] - sp * water[2])


def _sway_heave_limits(problem: DockingProblem, variant: str) -> tuple[float, float]:
    lim = problem.limits
    if variant == "idvd-kinematics":
        return 0.0, lim.heave_max_mps
    factor = {"loose": LOOSE_FACTOR, "body-axis": 0.0}.get(variant, 1.0)
    return lim.sway_max_mps * factor, lim.heave_max_mps * factor


def _pitch_rule(sin, cos, sqrt, pitch, p_dot):
    """``sin(pitch) |p_dot_h| + cos(pitch) d_dot``: zero when the pitch is the flight-path
    angle of the ground velocity ``p_dot`` (with the math of CasADi or numpy)."""
    return sin(pitch) * sqrt(p_dot[0] ** 2 + p_dot[1] ** 2 + 1e-12) + cos(pitch) * p_dot[2]


def _cone_nodes(problem: DockingProblem, positions: np.ndarray) -> tuple[int, ...]:
    """The nodes held inside the approach cone: from the first node of the guess within
    ``approach_length`` of the mouth to the last but one (the last is the mouth). The
    nodes before them are held outside that distance: held to the guess' nodes alone,
    a solution entered the ball elsewhere, 52 deg off the axis, and reached the cone 6 m
    from the mouth."""
    dist = np.linalg.norm(positions - problem.end_position, axis=1)
    idx = np.nonzero(dist <= problem.dock.approach_length_m)[0]
    if idx.size == 0:
        return ()
    return tuple(range(int(idx[0]), positions.shape[0] - 1))


def solve_min_time(problem: DockingProblem, variant: str = "matched",
                   initial: Trajectory | None = None, *, intervals: int = INTERVALS,
                   substeps: int = 2, max_iter: int = 3000) -> CollocationResult:
    """Minimum-time solution of ``problem`` (see the module docstring), initialised from
    ``initial`` (an IDVD plan's trajectory) or from the planner's coarse route."""
    import casadi as ca  # noqa: PLC0415 (optional dependency: imported only when used)

    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")
    t0 = time.perf_counter()
    lim = problem.limits
    c = np.asarray(problem.current_ned_mps, dtype=float)
    loose = variant == "loose"
    t_guess, x_guess, u_guess = (_guess_from_trajectory(problem, initial, intervals)
                                 if initial is not None else _guess_route(problem, intervals))
    # the dock heading, unwrapped to the turn the guess makes
    x_guess[-1, 3] = problem.end_yaw_unwrapped + 2.0 * math.pi * round(
        (x_guess[-1, 3] - problem.end_yaw_unwrapped) / (2.0 * math.pi))
    cone = () if loose else _cone_nodes(problem, x_guess[:, :3])

    opti = ca.Opti()
    X = opti.variable(6, intervals + 1)
    U = opti.variable(5, intervals)
    T = opti.variable()
    opti.minimize(T)
    xs, us = ca.SX.sym("x", 6), ca.SX.sym("u", 5)
    hs = ca.SX.sym("h")
    x = xs
    inner = []
    for _ in range(substeps):  # RK4 steps of one shooting interval
        k1 = _rhs(ca, x, us, c)
        k2 = _rhs(ca, x + 0.5 * hs * k1, us, c)
        k3 = _rhs(ca, x + 0.5 * hs * k2, us, c)
        k4 = _rhs(ca, x + hs * k3, us, c)
        x = x + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        inner.append(x[:3])
    # the intermediate RK4 points are kept out of the zones too (less corner cutting)
    mids = ca.vertcat(*inner[:-1]) if substeps > 1 else ca.SX.zeros(0, 1)
    step = ca.Function("step", [xs, us, hs], [x, mids]).map(intervals)
    h = T / (intervals * substeps)
    x_next, x_mid = step(X[:, :-1], U, ca.repmat(h, 1, intervals))
    opti.subject_to(X[:, 1:] == x_next)
    opti.subject_to(opti.bounded(0.2 * t_guess, T, 5.0 * t_guess))

    sway, heave = _sway_heave_limits(problem, variant)
    opti.subject_to(opti.bounded(lim.depth_min_m, X[2, :], lim.depth_max_m))
    opti.subject_to(opti.bounded(-lim.pitch_max_rad, X[4, :], lim.pitch_max_rad))
    opti.subject_to(opti.bounded(lim.surge_min_mps, X[5, :], lim.surge_max_mps))
    opti.subject_to(opti.bounded(-lim.yaw_rate_max_rad_s, U[0, :], lim.yaw_rate_max_rad_s))
    opti.subject_to(opti.bounded(-PITCH_RATE_MAX, U[1, :], PITCH_RATE_MAX))
    opti.subject_to(opti.bounded(-lim.accel_max_mps2, U[2, :], lim.accel_max_mps2))
    opti.subject_to(opti.bounded(-sway, U[3, :], sway))
    opti.subject_to(opti.bounded(-heave, U[4, :], heave))
    if variant == "idvd-kinematics" and intervals > 2:
        # at the first node of intervals 1 .. n - 2. Imposed at both ends of each interval,
        # the rule over-constrains the piecewise-constant controls (paper: 47.93 s at 80
        # intervals, 67.6 s at 30, against 47.48 and 47.6 s at one node)
        rule = _pitch_rule(ca.sin, ca.cos, ca.sqrt, xs[4], _rhs(ca, xs, us, c))
        rule_map = ca.Function("pitch_rule", [xs, us], [rule]).map(intervals - 2)
        opti.subject_to(rule_map(X[:, 1:-2], U[:, 1:-1]) == 0.0)
    for center, radius in zip(problem.sphere_centers_ned_m, problem.sphere_radii_m,
                              strict=True):
        rel = X[:3, :] - ca.DM(center)
        opti.subject_to(ca.sum1(rel * rel) >= float(radius) ** 2)
        for j in range(substeps - 1):
            rel = x_mid[3 * j:3 * j + 3, :] - ca.DM(center)
            opti.subject_to(ca.sum1(rel * rel) >= float(radius) ** 2)

    s = problem.start
    x_start = [*s.position_ned_m, s.yaw_rad, s.pitch_rad, _start_surge(problem)]
    opti.subject_to(X[:, 0] == ca.DM(x_start))
    opti.subject_to(U[3:5, 0] == 0.0)  # the start's water velocity is [u0, 0, 0]
    opti.subject_to(X[:3, -1] == ca.DM(problem.end_position))
    opti.subject_to(X[5, -1] == problem.dock.approach_speed_mps)
    if not loose:
        opti.subject_to(X[3, -1] == float(x_guess[-1, 3]))
        opti.subject_to(X[4, -1] == problem.dock.pitch_rad)
        opti.subject_to(U[3:5, -1] == 0.0)
        outward = -problem.dock.axis_ned
        cos_half = math.cos(0.5 * problem.dock.entrance_angle_rad)
        ball2 = (problem.dock.approach_length_m + BALL_MARGIN_M) ** 2
        # before the cone's nodes: outside the approach_length ball (none when no node of
        # the guess but the mouth is within it: then no node is held either way)
        for i in range(cone[0] if cone else 0):
            rel = X[:3, i] - ca.DM(problem.end_position)
            opti.subject_to(ca.dot(rel, rel) >= ball2)
        for i in cone:  # inside the cone: along >= |rel| cos(half)
            rel = X[:3, i] - ca.DM(problem.end_position)
            along = ca.dot(rel, ca.DM(outward))
            opti.subject_to(along >= 0.0)
            opti.subject_to(along * along >= cos_half**2 * ca.dot(rel, rel))

    opti.set_initial(X, x_guess.T)
    opti.set_initial(U, u_guess.T)
    opti.set_initial(T, t_guess)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": PRINT_LEVEL, "max_iter": max_iter, "tol": 1e-8,
                 "sb": "yes", "mu_strategy": "adaptive"})
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        sol = opti.solve()
        get = sol.value
        ok = True
    except RuntimeError:  # IPOPT did not converge: keep its last iterate
        get = opti.debug.value
        ok = False
    solve = time.perf_counter() - t1
    stats = opti.stats()
    t_f = float(get(T))
    states = np.asarray(get(X)).T.reshape(intervals + 1, 6)
    controls = np.asarray(get(U)).T.reshape(intervals, 5)
    return CollocationResult(
        variant=variant, success=ok and bool(stats.get("success", False)),
        return_status=str(stats.get("return_status", "")), flight_time_s=t_f,
        t_s=np.linspace(0.0, t_f, intervals + 1), states=states, controls=controls,
        solve_time_s=solve, build_time_s=build, iterations=int(stats.get("iter_count", -1)),
        substeps=substeps, cone_nodes=cone)


def dense_states(problem: DockingProblem, result: CollocationResult, per_interval: int = 20
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re-integrate from each shooting node with its controls: times (M,), states (M, 6),
    the control in force (M, 5); plus the node defects in ``result.extra`` terms."""
    n = result.controls.shape[0]
    dt = result.flight_time_s / n
    h = dt / per_interval
    c = np.asarray(problem.current_ned_mps, dtype=float)
    x = result.states[:-1].copy()
    out = [x]
    for _ in range(per_interval):
        x = _rk4_np(x, result.controls, h, c)
        out.append(x)
    traj = np.stack(out, axis=1)  # (n, per_interval + 1, 6)
    t = result.t_s[:-1, None] + h * np.arange(per_interval + 1)[None]
    ctrl = np.repeat(result.controls[:, None], per_interval + 1, axis=1)
    return t.reshape(-1), traj.reshape(-1, 6), ctrl.reshape(-1, 5)


def check_solution(problem: DockingProblem, result: CollocationResult,
                   per_interval: int = 20) -> dict[str, float]:
    """Worst violation of each constraint of ``result.variant`` (>= 0; 0 when met), on the
    dense re-integration (``defect`` is the largest gap between an interval's re-integrated
    end and the next node: a fine RK4 against the solve's coarse one)."""
    lim = problem.limits
    loose = result.variant == "loose"
    _, xs, us = dense_states(problem, result, per_interval)
    k = per_interval + 1
    ends = xs.reshape(-1, k, 6)[:, -1]
    sway, heave = _sway_heave_limits(problem, result.variant)
    z, pitch, u = xs[:, 2], xs[:, 4], xs[:, 5]
    v = {
        "defect_m": float(np.max(np.abs(ends[:, :3] - result.states[1:, :3]))),
        "depth": float(np.max(np.maximum(lim.depth_min_m - z, z - lim.depth_max_m))),
        "surge": float(np.max(np.maximum(lim.surge_min_mps - u, u - lim.surge_max_mps))),
        "sway": float(np.max(np.abs(us[:, 3])) - sway),
        "heave": float(np.max(np.abs(us[:, 4])) - heave),
        "pitch": float(np.max(np.abs(pitch)) - lim.pitch_max_rad),
        "yaw_rate": float(np.max(np.abs(us[:, 0])) - lim.yaw_rate_max_rad_s),
        "surge_accel": float(np.max(np.abs(us[:, 2])) - lim.accel_max_mps2),
        "no_fly": 0.0,
        "start": float(np.max(np.abs(result.states[0, :3] - problem.start_position))),
        "dock_position": float(np.max(np.abs(result.states[-1, :3] - problem.end_position))),
        "dock_surge": abs(float(result.states[-1, 5]) - problem.dock.approach_speed_mps),
    }
    if result.variant == "idvd-kinematics":  # imposed at the first node of intervals 1..n-2
        c = np.asarray(problem.current_ned_mps, dtype=float)
        x_at, u_at = result.states[1:-2], result.controls[1:-1]
        res = _pitch_rule(np.sin, np.cos, np.sqrt, x_at[:, 4], _rhs_np(x_at, u_at, c).T)
        v["pitch_rule"] = float(np.max(np.abs(res))) if res.size else 0.0
        # and between them, where the pitch drifts from the rule (reported, not imposed)
        x_in = xs.reshape(-1, k, 6)[1:-1].reshape(-1, 6)
        u_dense = us.reshape(-1, k, 5)[1:-1].reshape(-1, 5)
        res = _pitch_rule(np.sin, np.cos, np.sqrt, x_in[:, 4], _rhs_np(x_in, u_dense, c).T)
        v["pitch_rule_between_nodes"] = float(np.max(np.abs(res))) if res.size else 0.0
    if problem.sphere_radii_m.size:
        d = np.linalg.norm(xs[:, None, :3] - problem.sphere_centers_ned_m[None], axis=2)
        v["no_fly"] = float(np.max(problem.sphere_radii_m[None] - d))
    c = np.asarray(problem.current_ned_mps, dtype=float)
    s = problem.start
    v["start_state"] = float(np.max(np.abs(result.states[0, 3:] - np.array(
        [s.yaw_rad, s.pitch_rad, _start_surge(problem)]))))
    v["start_velocity"] = float(np.max(np.abs(
        _rhs_np(result.states[0], result.controls[0], c)[:3] - problem.start_velocity)))
    if not loose:
        v["dock_yaw"] = abs(math.remainder(
            float(result.states[-1, 3]) - problem.dock.entry_yaw_rad, 2.0 * math.pi))
        v["dock_pitch"] = abs(float(result.states[-1, 4]) - problem.dock.pitch_rad)
        v["dock_velocity"] = float(np.max(np.abs(
            _rhs_np(result.states[-1], result.controls[-1], c)[:3] - problem.end_velocity)))
        # the planner's own check: within approach_length of the mouth inside the cone,
        # between the nodes too
        v["cone"] = float(np.max(cone_violation(problem, xs[:, :3])))
    return {name: max(val, 0.0) for name, val in v.items()}
