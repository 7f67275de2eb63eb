"""What the setpoints follow, sampled at vehicle time: a plan, a straight line, a point.

Pure functions over :class:`companion.guidance_types.Reference`. A plan is sampled at
``t - t0`` and continued past its end in a straight line at its final velocity. The
"coast" line (flown while a first plan is computed) holds the heading and depth at a
cruise water speed; the "axis" line runs down the dock axis through the funnel at the
dock's approach water speed, crabbed against the current so the ground track stays on
the axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import Vec3
from companion.guidance_types import Reference
from companion.planner import DockingProblem, PlanResult, Trajectory, VehicleStart
from companion.telemetry import VehicleState

AXIS_LEAD_S = 0.0


@dataclass(frozen=True, slots=True)
class RefSample:
    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    accel_ned_mps2: Vec3
    yaw_rad: float
    pitch_rad: float
    yaw_rate_rad_s: float


def _v3(a: np.ndarray | tuple[float, ...]) -> Vec3:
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
        if tau <= traj.duration_s:
            return RefSample(s.position_ned_m, s.velocity_ned_mps, s.accel_ned_mps2,
                             s.yaw_rad, pitch, s.yaw_rate_rad_s)
        extra = tau - traj.duration_s
        p = np.asarray(s.position_ned_m) + extra * np.asarray(s.velocity_ned_mps)
        return RefSample(_v3(p), s.velocity_ned_mps, (0.0, 0.0, 0.0), s.yaw_rad, pitch, 0.0)
    if ref.kind == "line":
        v = np.asarray(ref.velocity_ned_mps)
        p = np.asarray(ref.origin_ned_m) + (t_s - ref.t0_s) * v
        return RefSample(_v3(p), ref.velocity_ned_mps, (0.0, 0.0, 0.0), ref.yaw_rad, 0.0, 0.0)
    if ref.kind == "axis":  # abreast of the vehicle on the axis, a little ahead
        axis = np.asarray(ref.velocity_ned_mps)
        speed = float(np.linalg.norm(axis))
        unit = axis / speed
        mouth = np.asarray(ref.origin_ned_m)
        along = 0.0 if vehicle_ned_m is None else float((np.asarray(vehicle_ned_m) - mouth)
                                                        @ unit)
        p = mouth + (along + AXIS_LEAD_S * speed) * unit
        return RefSample(_v3(p), ref.velocity_ned_mps, (0.0, 0.0, 0.0), ref.yaw_rad, 0.0, 0.0)
    # point: head for it at cruise speed
    target = np.asarray(ref.origin_ned_m)
    here = target if vehicle_ned_m is None else np.asarray(vehicle_ned_m)
    d = target - here
    dist = float(np.linalg.norm(d))
    v = d / dist * cruise_mps if dist > 1e-6 else np.zeros(3)
    yaw = math.atan2(float(d[1]), float(d[0])) if dist > 1e-6 else ref.yaw_rad
    return RefSample(_v3(target), _v3(v), (0.0, 0.0, 0.0), yaw, 0.0, 0.0)


def coast_line(state: VehicleState, current_ned_mps: np.ndarray, cruise_mps: float,
               surge_max_mps: float) -> Reference:
    """Straight on at the present heading and depth, at least at cruise water speed."""
    yaw = state.yaw_rad
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    water = np.asarray(state.velocity_ned_mps) - current_ned_mps
    speed = min(max(float(water @ heading), cruise_mps), surge_max_mps)
    ground = heading * speed + np.array([current_ned_mps[0], current_ned_mps[1], 0.0])
    return Reference("line", state.position_t_boot_s, origin_ned_m=state.position_ned_m,
                     velocity_ned_mps=_v3(ground), yaw_rad=yaw)


def axis_speed(axis: np.ndarray, current_ned_mps: np.ndarray, water_mps: float) -> float:
    """Ground speed along ``axis`` that needs water speed ``water_mps`` in the current."""
    ac = float(axis @ current_ned_mps)
    disc = water_mps * water_mps - float(current_ned_mps @ current_ned_mps) + ac * ac
    return ac + math.sqrt(max(disc, 0.0))


def axis_line(problem: DockingProblem, dock_ned_m: Vec3, t0_s: float) -> Reference:
    """Down the dock axis at the approach water speed, abreast of the vehicle: the position
    target is the vehicle's projection on the axis plus ``AXIS_LEAD_S`` of travel, so the
    speed comes from the velocity feed-forward and the position loop only steers."""
    axis = problem.dock.axis_ned
    c = np.asarray(problem.current_ned_mps, dtype=float)
    speed = axis_speed(axis, c, problem.dock.approach_speed_mps)
    ground = axis * speed
    water = ground - c
    yaw = math.atan2(float(water[1]), float(water[0]))
    return Reference("axis", t0_s, origin_ned_m=_v3(np.asarray(dock_ned_m)),
                     velocity_ned_mps=_v3(ground), yaw_rad=yaw)


def start_of(ref: Reference, t_s: float) -> VehicleStart:
    """The planner's start state: the reference at ``t_s``."""
    s = sample(ref, t_s)
    return VehicleStart(s.position_ned_m, s.velocity_ned_mps, s.yaw_rad, s.pitch_rad,
                        s.yaw_rate_rad_s, s.accel_ned_mps2)


def dock_frame(problem: DockingProblem, dock_ned_m: Vec3, p_ned_m: Vec3) -> tuple[float, float]:
    """(along, radial): the signed distance past the mouth plane along the dock axis and
    the distance from the axis."""
    axis = problem.dock.axis_ned
    rel = np.asarray(p_ned_m) - np.asarray(dock_ned_m)
    along = float(rel @ axis)
    return along, float(np.linalg.norm(rel - along * axis))


def nearest(traj: Trajectory, position_ned_m: Vec3) -> tuple[int, float]:
    """Index of the plan sample nearest ``position_ned_m`` and its distance."""
    gaps = np.linalg.norm(traj.position_ned_m - np.asarray(position_ned_m), axis=1)
    i = int(np.argmin(gaps))
    return i, float(gaps[i])


def adopt(vehicle: VehicleState | None, plan: PlanResult, t_start_s: float
          ) -> tuple[Reference, float]:
    """A new plan timed from its point nearest the vehicle (a plan is a path first: its
    clock follows the vehicle), and the vehicle's distance from it."""
    tr = plan.trajectory
    if vehicle is None or tr is None:
        return Reference("plan", t_start_s, plan=plan), 0.0
    i, gap = nearest(tr, vehicle.position_ned_m)
    return Reference("plan", vehicle.position_t_boot_s - float(tr.t_s[i]), plan=plan), gap


def retime(ref: Reference, want: RefSample, position_ned_m: Vec3, gain: float) -> Reference:
    """Slide the plan's time origin so the reference stays abreast of the vehicle: the path
    is kept, its timing follows the vehicle (a vehicle that fell behind a plan riding the
    surge limit could never catch up, and would reach the mouth too fast)."""
    vel = np.asarray(want.velocity_ned_mps)
    speed2 = float(vel @ vel)
    if speed2 < 0.01:
        return ref
    along = float((np.asarray(position_ned_m) - np.asarray(want.position_ned_m)) @ vel)
    return Reference("plan", ref.t0_s - gain * along / speed2, plan=ref.plan)
