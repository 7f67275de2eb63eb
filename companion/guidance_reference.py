"""What the setpoints follow, sampled at vehicle time: a plan, a straight line, a point.

Pure functions over :class:`companion.guidance_types.Reference`. A plan is sampled at
``t - t0`` and continued past its end in a straight line at its final velocity. The
"coast" line (flown while a first plan is computed) holds the heading and depth at a
cruise water speed; the loiter circle (flown while a retry's plan is computed) turns
away from the dock; the "axis" line runs down the dock axis through the funnel at the
dock's approach water speed, crabbed against the current so the ground track stays on
the axis, and is flown onto the axis by line of sight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import Vec3
from companion.geometry import hull_axis_ned
from companion.guidance_types import GuidanceConfig, Reference
from companion.planner import DockingProblem, PlanResult, Trajectory, VehicleStart
from companion.telemetry import VehicleState

# the run down the axis (line of sight): assumed, a lookahead of 3 m and at most 15 deg of
# intercept (three quarters of the funnel's half-angle on the paper's dock)
AXIS_LOOKAHEAD_M = 3.0
AXIS_INTERCEPT_MAX_RAD = math.radians(15.0)
# The coast line is flown until a first plan comes back (a few seconds): it must not run
# the vehicle into a no-fly zone meanwhile (a vehicle that drifted towards one before
# GUIDED was). Assumed: 20 s of travel ahead kept clear, headings tried 5 deg apart.
COAST_CLEAR_S = 20.0
COAST_SAMPLES = 81  # along those 20 s: 0.25 s apart
COAST_TURN_STEP_RAD = math.radians(5.0)
COAST_TURNS = 36  # to 180 deg either way
COAST_TURN_SHARE = 0.8  # of the heading-rate limit: a turn the autopilot can follow
LOITER_S = 3600.0  # a loiter circle's turn: longer than any plan takes
# A vehicle a little short of a plan's start (a replan starts where the reference was
# predicted to be) is put on the line leading into it: assumed, at most 1 s of the start
# velocity (2 m at the surge limit), an error of timing, not of place.
LEAD_IN_MAX_S = 1.0


@dataclass(frozen=True, slots=True)
class RefSample:
    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    accel_ned_mps2: Vec3
    yaw_rad: float
    pitch_rad: float
    yaw_rate_rad_s: float


def vec3(a: np.ndarray | tuple[float, ...]) -> Vec3:
    """A 3-vector as a tuple of floats."""
    return (float(a[0]), float(a[1]), float(a[2]))


def sample(ref: Reference, t_s: float, vehicle_ned_m: Vec3 | None = None,
           cruise_mps: float = 1.0) -> RefSample:
    """The reference at vehicle time ``t_s``."""
    if ref.kind == "plan":
        assert ref.plan is not None and ref.plan.trajectory is not None
        traj = ref.plan.trajectory
        tau = t_s - ref.t0_s
        s = traj.sample(tau)
        pitch = float(np.interp(s.t_s, traj.t_s, traj.pitch_rad))
        if 0.0 <= tau <= traj.duration_s:
            return RefSample(s.position_ned_m, s.velocity_ned_mps, s.accel_ned_mps2,
                             s.yaw_rad, pitch, s.yaw_rate_rad_s)
        # before the plan's start and past its end: straight on at the velocity there
        extra = tau if tau < 0.0 else tau - traj.duration_s
        p = np.asarray(s.position_ned_m) + extra * np.asarray(s.velocity_ned_mps)
        return RefSample(vec3(p), s.velocity_ned_mps, (0.0, 0.0, 0.0), s.yaw_rad, pitch, 0.0)
    if ref.kind == "line":
        lp, lv, la, lyaw, lrate = line_states(ref, np.array([t_s - ref.t0_s]))
        return RefSample(vec3(lp[0]), vec3(lv[0]), vec3(la[0]), float(lyaw[0]), 0.0,
                         float(lrate[0]))
    if ref.kind == "axis":
        return _axis_sample(ref, vehicle_ned_m)
    # point: head for it at cruise speed
    target = np.asarray(ref.origin_ned_m)
    here = target if vehicle_ned_m is None else np.asarray(vehicle_ned_m)
    d = target - here
    dist = float(np.linalg.norm(d))
    v = d / dist * cruise_mps if dist > 1e-6 else np.zeros(3)
    yaw = math.atan2(float(d[1]), float(d[0])) if dist > 1e-6 else ref.yaw_rad
    return RefSample(vec3(target), vec3(v), (0.0, 0.0, 0.0), yaw, 0.0, 0.0)


def _axis_sample(ref: Reference, vehicle_ned_m: Vec3 | None) -> RefSample:
    """The run down the axis as line-of-sight guidance: towards the point ``AXIS_LOOKAHEAD_M``
    down the axis from the vehicle's projection on it, the intercept angle at most
    ``AXIS_INTERCEPT_MAX_RAD``, at the axis' ground speed; the position target is the
    vehicle itself, so the autopilot's position loop adds nothing to that course. (With the
    target on the axis abreast of the vehicle, the position loop turned a 1.5 m offset into
    a 45 deg cut and an entry steeper than the funnel.)"""
    axis = np.asarray(ref.velocity_ned_mps)
    speed = float(np.linalg.norm(axis))
    unit = axis / speed
    mouth = np.asarray(ref.origin_ned_m)
    if vehicle_ned_m is None:
        return RefSample(vec3(mouth), ref.velocity_ned_mps, (0.0, 0.0, 0.0), ref.yaw_rad, 0.0,
                         0.0)
    here = np.asarray(vehicle_ned_m, dtype=float)
    rel = here - mouth
    off = rel - float(rel @ unit) * unit  # from the axis to the vehicle
    e = float(np.linalg.norm(off))
    angle = min(math.atan2(e, AXIS_LOOKAHEAD_M), AXIS_INTERCEPT_MAX_RAD)
    toward = -off / e if e > 1e-9 else np.zeros(3)
    v = speed * (math.cos(angle) * unit + math.sin(angle) * toward)
    return RefSample(vec3(here), vec3(v), (0.0, 0.0, 0.0), ref.yaw_rad, 0.0, 0.0)


def line_states(ref: Reference, tau_s: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Position, ground velocity, acceleration (each (T, 3)), heading and heading rate (T,)
    of a ``line`` reference ``tau_s`` (T,) after its ``t0_s``: its turn, then straight."""
    tau = np.asarray(tau_s, dtype=float)
    origin = np.asarray(ref.origin_ned_m, dtype=float)
    v1 = np.asarray(ref.velocity_ned_mps, dtype=float)
    r, turn = ref.turn_rate_rad_s, ref.turn_s
    if r == 0.0 or turn <= 0.0:
        return (origin + tau[:, None] * v1, np.broadcast_to(v1, (tau.size, 3)),
                np.zeros((tau.size, 3)), np.full(tau.size, ref.yaw_rad), np.zeros(tau.size))
    c = np.asarray(ref.current_ned_mps, dtype=float)
    u = float(np.linalg.norm((v1 - c)[:2]))
    psi0 = ref.yaw_rad - r * turn
    t_in = np.minimum(tau, turn)
    psi = psi0 + r * t_in
    arc = np.column_stack([np.sin(psi) - math.sin(psi0), math.cos(psi0) - np.cos(psi),
                           np.zeros(tau.size)]) * (u / r)
    p = origin + t_in[:, None] * c + arc + np.maximum(tau - turn, 0.0)[:, None] * v1
    turning = tau < turn
    h = np.column_stack([np.cos(psi), np.sin(psi), np.zeros(tau.size)])
    v = u * h + c
    a = np.where(turning[:, None], u * r * np.column_stack(
        [-np.sin(psi), np.cos(psi), np.zeros(tau.size)]), 0.0)
    return p, v, a, psi, np.where(turning, r, 0.0)


def _keeps_clear(ref: Reference, centers: np.ndarray, radii: np.ndarray
                 ) -> tuple[bool, float]:
    """Whether ``COAST_CLEAR_S`` of the line keep out of every sphere (one the vehicle is
    already inside: the line must end its turn heading out of it), and the least
    clearance of that stretch from the spheres (m; those it starts inside of apart)."""
    if radii.size == 0:
        return True, math.inf
    origin = np.asarray(ref.origin_ned_m, dtype=float)
    inside = np.linalg.norm(centers - origin, axis=1) < radii
    tau = np.linspace(0.0, COAST_CLEAR_S, COAST_SAMPLES)
    p, _v, _a, _yaw, _rate = line_states(ref, np.append(tau, ref.turn_s))
    p, end = p[:-1], p[-1]  # the straight line starts at the turn's end
    gap = np.linalg.norm(p[:, None, :] - centers[None], axis=2) - radii  # (T, K)
    leaving = (centers - end) @ np.asarray(ref.velocity_ned_mps) < 0.0
    ok = np.where(inside, leaving, gap.min(axis=0) > 0.0)
    room = float(gap[:, ~inside].min()) if (~inside).any() else math.inf
    return bool(ok.all()), room


def coast_line(state: VehicleState, current_ned_mps: np.ndarray, cruise_mps: float,
               surge_max_mps: float, *, yaw_rate_max_rad_s: float = math.inf,
               centers_ned_m: np.ndarray | None = None, radii_m: np.ndarray | None = None
               ) -> Reference:
    """Straight on at the present depth, at least at cruise water speed: at the present
    heading when that keeps ``COAST_CLEAR_S`` of travel out of the no-fly spheres
    (``centers_ned_m`` (K, 3), ``radii_m`` grown), else turning at ``COAST_TURN_SHARE`` of
    the heading-rate limit to the heading nearest the present one that does (of two as
    near, the one with more room): a line the vehicle can fly, so a plan can start on it.

    Too close to a zone for any such turn to keep clear: the line from the vehicle's
    position on the nearest heading that does, at once (the vehicle turns onto it as it
    can, behind it, but the first plan starts clear of the zone: from inside one no plan
    is feasible); failing that too, the turn with the most room."""
    centers = np.zeros((0, 3)) if centers_ned_m is None else np.asarray(centers_ned_m)
    radii = np.zeros(0) if radii_m is None else np.asarray(radii_m)
    yaw0 = state.yaw_rad
    h0 = np.array([math.cos(yaw0), math.sin(yaw0), 0.0])
    water = np.asarray(state.velocity_ned_mps) - current_ned_mps
    speed = min(max(float(water @ h0), cruise_mps), surge_max_mps)
    c_h = (float(current_ned_mps[0]), float(current_ned_mps[1]), 0.0)
    rate = COAST_TURN_SHARE * yaw_rate_max_rad_s

    def line(turn: float, flyable: bool) -> Reference:
        yaw = yaw0 + turn
        ground = np.array([math.cos(yaw), math.sin(yaw), 0.0]) * speed + np.asarray(c_h)
        turning = flyable and turn != 0.0 and math.isfinite(rate)
        return Reference("line", state.position_t_boot_s, origin_ned_m=state.position_ned_m,
                         velocity_ned_mps=vec3(ground), yaw_rad=yaw,
                         turn_rate_rad_s=math.copysign(rate, turn) if turning else 0.0,
                         turn_s=abs(turn) / rate if turning else 0.0, current_ned_mps=c_h)

    best: tuple[float, Reference] | None = None
    for flyable in (True, False):
        for k in range(COAST_TURNS + 1):
            found = []
            for sign in ((0.0,) if k == 0 else (1.0, -1.0)):
                ref = line(sign * k * COAST_TURN_STEP_RAD, flyable)
                ok, room = _keeps_clear(ref, centers, radii)
                if ok:
                    found.append((room, ref))
                elif flyable and (best is None or room > best[0]):
                    best = (room, ref)
            if found:
                return max(found, key=lambda x: x[0])[1]
    assert best is not None
    return best[1]


def loiter_circle(state: VehicleState, current_ned_mps: np.ndarray, cruise_mps: float,
                  surge_max_mps: float, *, yaw_rate_max_rad_s: float, away_from_ned_m: Vec3,
                  toward: bool = False) -> Reference | None:
    """A circle from the vehicle at its depth and the cruise water speed, drifting with the
    current, turning at ``COAST_TURN_SHARE`` of the heading-rate limit to the side away
    from ``away_from_ned_m`` (``toward``: to its side): a ``line`` whose turn lasts
    ``LOITER_S``; None without a finite heading-rate limit. Flown while a retry's plan is
    computed: wherever that plan starts on it, the vehicle is still near when the plan
    comes back, however late (on a straight coast line it runs on at up to the surge
    limit, 10-40 m in a slow plan's time). At the cruise speed, not the vehicle's (the
    point flown back to the stand-off point is flown at up to 2 m/s): the circle is half
    as wide, and a vehicle faster than it has slowed to it within a few seconds, before a
    plan starting ``plan_lead_max_s`` along it."""
    yaw0 = state.yaw_rad
    speed = min(cruise_mps, surge_max_mps)
    rate = COAST_TURN_SHARE * yaw_rate_max_rad_s
    if not (math.isfinite(rate) and rate > 0.0):
        return None
    to = np.asarray(away_from_ned_m, dtype=float) - np.asarray(state.position_ned_m)
    side = math.cos(yaw0) * to[1] - math.sin(yaw0) * to[0]  # > 0: the point is to starboard
    rate = -rate if (side > 0.0) != toward else rate
    yaw_end = yaw0 + rate * LOITER_S
    c_h = (float(current_ned_mps[0]), float(current_ned_mps[1]), 0.0)
    ground = np.array([math.cos(yaw_end), math.sin(yaw_end), 0.0]) * speed + np.asarray(c_h)
    return Reference("line", state.position_t_boot_s, origin_ned_m=state.position_ned_m,
                     velocity_ned_mps=vec3(ground), yaw_rad=yaw_end, turn_rate_rad_s=rate,
                     turn_s=LOITER_S, current_ned_mps=c_h)


def loiter_path(ref: Reference) -> np.ndarray:
    """Positions (T, 3) of a loiter circle over one revolution and ``COAST_CLEAR_S`` more:
    what must keep clear for it to be flown."""
    span = 2.0 * math.pi / abs(ref.turn_rate_rad_s) + COAST_CLEAR_S
    return line_states(ref, np.linspace(0.0, span, 4 * COAST_SAMPLES))[0]


def is_loiter(ref: Reference | None) -> bool:
    """Whether ``ref`` is a :func:`loiter_circle`."""
    return ref is not None and ref.kind == "line" and ref.turn_s >= LOITER_S


def axis_speed(axis: np.ndarray, current_ned_mps: np.ndarray, water_mps: float) -> float:
    """Ground speed along ``axis`` that needs water speed ``water_mps`` in the current."""
    ac = float(axis @ current_ned_mps)
    disc = water_mps * water_mps - float(current_ned_mps @ current_ned_mps) + ac * ac
    return ac + math.sqrt(max(disc, 0.0))


def nose_aim(cfg: GuidanceConfig, dock_ned_m: Vec3, yaw_rad: float | None = None) -> Vec3:
    """Where the reported position must be for the nose to be at ``dock_ned_m``: the nose's
    distance back along the hull's axis at the mouth (heading ``yaw_rad``, by default the
    plan's entry heading, crabbed into a cross current; the dock's pitch). A plan to it
    ends with the nose in the mouth, at the entry velocity."""
    d = cfg.problem.dock
    hull = hull_axis_ned(d.entry_yaw_rad if yaw_rad is None else yaw_rad, d.pitch_rad)
    n = cfg.nose_ahead_m
    return (dock_ned_m[0] - n * hull[0], dock_ned_m[1] - n * hull[1], dock_ned_m[2] - n * hull[2])


def nose_ned_m(cfg: GuidanceConfig, v: VehicleState) -> Vec3:
    """Where the vehicle's nose is: ``nose_ahead_m`` ahead of its position on the hull's
    axis (the checks at the dock judge it, as the funnel does)."""
    hull, n, p = hull_axis_ned(v.yaw_rad, v.pitch_rad), cfg.nose_ahead_m, v.position_ned_m
    return (p[0] + n * hull[0], p[1] + n * hull[1], p[2] + n * hull[2])


def axis_line(cfg: GuidanceConfig, dock_ned_m: Vec3, t0_s: float) -> Reference:
    """Down the dock axis at the approach water speed, the hull headed along the water
    velocity (crabbed into a cross current) and its nose on the axis (:func:`nose_aim`);
    sampled as line-of-sight guidance onto the axis, see :func:`_axis_sample`."""
    problem = cfg.problem
    axis = problem.dock.axis_ned
    c = np.asarray(problem.current_ned_mps, dtype=float)
    speed = axis_speed(axis, c, problem.dock.approach_speed_mps)
    ground = axis * speed
    water = ground - c
    yaw = math.atan2(float(water[1]), float(water[0]))
    return Reference("axis", t0_s, origin_ned_m=nose_aim(cfg, dock_ned_m, yaw),
                     velocity_ned_mps=vec3(ground), yaw_rad=yaw)


def start_of(ref: Reference, t_s: float) -> VehicleStart:
    """The planner's start state: the reference at ``t_s``."""
    s = sample(ref, t_s)
    return VehicleStart(s.position_ned_m, s.velocity_ned_mps, s.yaw_rad, s.pitch_rad,
                        s.yaw_rate_rad_s, s.accel_ned_mps2)


def dock_frame(problem: DockingProblem, dock_ned_m: Vec3, p_ned_m: Vec3) -> tuple[float, float]:
    """(along, radial): the signed distance past the mouth plane along the dock axis and
    the distance from the axis."""
    d = problem.dock  # in scalars: this runs several times for every telemetry sample
    cp = math.cos(d.pitch_rad)
    ax, ay, az = cp * math.cos(d.yaw_rad), cp * math.sin(d.yaw_rad), -math.sin(d.pitch_rad)
    rx, ry, rz = p_ned_m[0] - dock_ned_m[0], p_ned_m[1] - dock_ned_m[1], p_ned_m[2] - dock_ned_m[2]
    along = rx * ax + ry * ay + rz * az
    return along, math.sqrt((rx - along * ax) ** 2 + (ry - along * ay) ** 2
                            + (rz - along * az) ** 2)


def nearest(traj: Trajectory, position_ned_m: Vec3) -> tuple[int, float]:
    """Index of the plan sample nearest ``position_ned_m`` and its distance."""
    gaps = np.linalg.norm(traj.position_ned_m - np.asarray(position_ned_m), axis=1)
    i = int(np.argmin(gaps))
    return i, float(gaps[i])


def adopt(vehicle: VehicleState | None, plan: PlanResult, t_start_s: float
          ) -> tuple[Reference, float]:
    """A new plan timed from its point nearest the vehicle (a plan is a path first: its
    clock follows the vehicle), and the vehicle's distance from it. A vehicle short of the
    plan's start is put abreast of it on the line that leads in along the start velocity
    (:func:`sample` before the start; at most ``LEAD_IN_MAX_S`` back): timed from the
    first point, the reference began ahead of the vehicle by its shortfall plus what the
    plan flies until the next setpoint, 0.2 m at a replan of the paper's demo, a step the
    position loop chased. The distance is to the plan itself, its first point there."""
    tr = plan.trajectory
    if vehicle is None or tr is None:
        return Reference("plan", t_start_s, plan=plan), 0.0
    i, gap = nearest(tr, vehicle.position_ned_m)
    t0 = vehicle.position_t_boot_s - float(tr.t_s[i])
    v0 = tr.velocity_ned_mps[0]
    speed2 = float(v0 @ v0)
    if i == 0 and speed2 > 0.01:
        rel = tr.position_ned_m[0] - np.asarray(vehicle.position_ned_m)
        short = float(rel @ v0) / speed2  # seconds of the start velocity
        t0 += min(max(short, 0.0), LEAD_IN_MAX_S)
    return Reference("plan", t0, plan=plan), gap


def retime(ref: Reference, want: RefSample, position_ned_m: Vec3, gain: float,
           t_s: float) -> Reference:
    """Slide the plan's time origin so the reference ``want`` (sampled at the vehicle's
    time ``t_s``) stays abreast of the vehicle: the path is kept, its timing follows the
    vehicle (a vehicle that fell behind a plan riding the surge limit could never catch
    up, and would reach the mouth too fast). Short of the plan's start the reference runs
    on the line leading in (:func:`sample`), at most ``LEAD_IN_MAX_S`` of it: a vehicle
    further back is off the plan (held at that point, its error grows to an abort), not
    followed back along a line nobody planned."""
    vel = np.asarray(want.velocity_ned_mps)
    speed2 = float(vel @ vel)
    if speed2 < 0.01:
        return ref
    along = float((np.asarray(position_ned_m) - np.asarray(want.position_ned_m)) @ vel)
    return Reference("plan", min(ref.t0_s - gain * along / speed2, t_s + LEAD_IN_MAX_S),
                     plan=ref.plan)
