"""The dock judge: decides docked / missed / collision where the vehicle crosses the mouth.

The mouth plane passes through the true mouth centre, normal to the dock axis (the entry
direction). A crossing counts when the vehicle's nose goes through it in the entry
direction: the point ``nose_m`` ahead of the position (the centre of buoyancy) along the
hull's axis, which is what a funnel catches or the rim strikes; a hull crabbing into a
current carries its nose ``nose_m sin(crab)`` to the side of the centre's path. The
crossing point and velocity are interpolated between two physics steps; the velocity is
the centre's (assumed: the turn rate near the mouth is small, so the nose moves with it).
There:

- offset from the mouth centre > mouth radius + hull radius: ``missed`` (clear of the rim);
- offset > mouth radius - hull radius: ``collision`` (the hull strikes the rim);
- course against the axis > half the entrance angle: ``collision`` (hits the funnel wall);
- hull heading against the dock's yaw > half the entrance angle: ``collision`` (assumed: a
  hull yawed past the funnel's wall, crabbing into a current, strikes it);
- speed over ground relative to the dock > the maximum entry speed: ``collision``;
- otherwise ``docked``.

Without a crossing, :meth:`DockJudge.timeout` gives ``timeout`` with the closest approach.

With ``again_after_miss`` (the emulator's judge) a ``missed`` is not the end: the vehicle
passed clear of the rim and may come round for another attempt, as at a real dock. The
miss is returned and kept in ``misses``; the verdict (``result``) is the first ``docked``
or ``collision`` after it, or, when time runs out, the last miss. Without it (the Monte
Carlo loop, which measures one approach) the first crossing judged is the verdict.

The true dock is the scenario's ``[dock]`` moved by ``[sim.dock_truth]`` (offset, yaw
offset, constant drift), so it can differ from what the companion was told.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from companion.config import Dock, Scenario
from companion.geometry import hull_axis_ned
from sitl_sim.sim_config import DockTruthConfig, SimConfig


class Outcome(StrEnum):
    DOCKED = "docked"
    MISSED = "missed"
    COLLISION = "collision"
    TIMEOUT = "timeout"


@dataclass(frozen=True, slots=True)
class DockResult:
    """The emulator's verdict; :meth:`to_dict` is the result JSON's core."""

    outcome: Outcome
    sim_time_s: float
    mouth_offset_m: float
    approach_angle_deg: float
    speed_mps: float
    reason: str
    crossing_position_ned_m: tuple[float, float, float] | None
    closest_approach_m: float
    mouth_radius_m: float
    hull_radius_m: float
    max_approach_angle_deg: float
    max_entry_speed_mps: float
    hull_yaw_deg: float = math.nan  # heading against the dock's yaw at the crossing
    nose_m: float = 0.0  # the judged point, this far ahead of the position on the hull axis

    def status_text(self) -> str:
        """The STATUSTEXT of the verdict (at most 50 characters): the crossing's figures,
        or for a timeout, which has no crossing, how near the vehicle came."""
        if not math.isfinite(self.mouth_offset_m):
            return f"Dock: {self.outcome} closest {self.closest_approach_m:.2f}m"
        return (f"Dock: {self.outcome} off {self.mouth_offset_m:.2f}m "
                f"ang {self.approach_angle_deg:.1f}deg v {self.speed_mps:.2f}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["outcome"] = str(self.outcome)
        for k, v in d.items():  # JSON has no NaN: unknown figures are null
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d


@dataclass(frozen=True, slots=True)
class DockPose:
    mouth_ned_m: np.ndarray  # shape (3,)
    axis_ned: np.ndarray  # unit entry direction, shape (3,)
    velocity_ned_mps: np.ndarray  # the dock's own drift, shape (3,)
    yaw_rad: float = 0.0


def true_dock_pose(dock: Dock, truth: DockTruthConfig, t_s: float) -> DockPose:
    """Where the dock really is at simulated time ``t_s``."""
    drift = np.asarray(truth.drift_mps, dtype=float)
    mouth = np.asarray(dock.position_ned_m, float) + np.asarray(truth.offset_m) + drift * t_s
    yaw = dock.yaw_rad + truth.yaw_offset_rad
    cp = math.cos(dock.pitch_rad)
    axis = np.array([cp * math.cos(yaw), cp * math.sin(yaw), -math.sin(dock.pitch_rad)])
    return DockPose(mouth, axis, drift, yaw)


class DockJudge:
    """Feed it every physics step with :meth:`update`; it returns each judged crossing (a
    miss, with ``again_after_miss``, is not the verdict: see the module docstring)."""

    def __init__(self, dock: Dock, truth: DockTruthConfig, hull_radius_m: float,
                 max_entry_speed_mps: float, *, again_after_miss: bool = False,
                 nose_m: float = 0.0) -> None:
        self.dock = dock
        self.nose_m = nose_m
        self.truth = truth
        self.hull_radius_m = hull_radius_m
        self.max_entry_speed_mps = max_entry_speed_mps
        self.max_angle_rad = 0.5 * dock.entrance_angle_rad
        self._prev: tuple[float, np.ndarray, np.ndarray, float] | None = None
        self._closest_m = math.inf
        self.result: DockResult | None = None
        self.again_after_miss = again_after_miss
        self.misses: list[DockResult] = []
        # a dock that does not drift has one pose: compute it once
        still = not any(truth.drift_mps)
        self._static = true_dock_pose(dock, truth, 0.0) if still else None
        # crossing the mouth plane farther than this from the mouth is manoeuvring, not an
        # attempt at the dock: it is not judged (the companion's mouth check uses the same)
        self.judge_radius_m = dock.crossing_zone_m

    @classmethod
    def for_scenario(cls, scenario: Scenario, sim: SimConfig, nose_m: float, *,
                     again_after_miss: bool = False) -> DockJudge:
        """The judge of ``scenario``'s funnel where ``[sim.dock_truth]`` puts it, with the
        entry speed limit ``[sim].max_entry_speed`` gives it (the dock's otherwise)."""
        max_entry = sim.max_entry_speed_mps or scenario.dock.entry_speed_limit_mps
        return cls(scenario.dock, sim.dock_truth, scenario.vehicle.radius_m, max_entry,
                   again_after_miss=again_after_miss, nose_m=nose_m)

    def pose(self, t_s: float) -> DockPose:
        if self._static is not None:
            return self._static
        return true_dock_pose(self.dock, self.truth, t_s)

    def update(self, t_s: float, position_ned_m: tuple[float, float, float],
               velocity_ned_mps: tuple[float, float, float],
               yaw_rad: float | None = None, pitch_rad: float = 0.0) -> DockResult | None:
        """The verdict if the vehicle's nose crossed the mouth plane since the last call.
        Without the hull's heading ``yaw_rad`` the position itself is judged, and the hull's
        heading is not."""
        if self.result is not None:
            return None
        pose = self.pose(t_s)
        if yaw_rad is not None and self.nose_m:
            # in scalars: this runs every physics step (a rotation matrix cost 2.3 us of
            # the 3.4 us an update took)
            h, n, q = hull_axis_ned(yaw_rad, pitch_rad), self.nose_m, position_ned_m
            position_ned_m = (q[0] + n * h[0], q[1] + n * h[1], q[2] + n * h[2])
        p = np.asarray(position_ned_m, dtype=float)
        v = np.asarray(velocity_ned_mps, dtype=float) - pose.velocity_ned_mps
        rel = p - pose.mouth_ned_m
        s = float(rel @ pose.axis_ned)
        self._closest_m = min(self._closest_m, float(np.linalg.norm(rel)))
        prev, self._prev = self._prev, (t_s, rel, v, s)
        if prev is None or not (prev[3] < 0.0 <= s):
            return None
        t0, rel0, v0, s0 = prev
        f = -s0 / (s - s0) if s != s0 else 1.0
        rel_x = rel0 + f * (rel - rel0)
        v_x = v0 + f * (v - v0)
        t_x = t0 + f * (t_s - t0)
        radial = rel_x - float(rel_x @ pose.axis_ned) * pose.axis_ned
        if float(np.linalg.norm(radial)) > self.judge_radius_m:
            return None
        verdict = self._verdict(t_x, rel_x, v_x, pose, yaw_rad)
        if verdict.outcome == Outcome.MISSED and self.again_after_miss:
            self.misses.append(verdict)  # clear of the rim: it may come round again
        else:
            self.result = verdict
        return verdict

    def _verdict(self, t_s: float, rel: np.ndarray, v: np.ndarray, pose: DockPose,
                 yaw_rad: float | None) -> DockResult:
        radial = rel - float(rel @ pose.axis_ned) * pose.axis_ned
        offset = float(np.linalg.norm(radial))
        speed = float(np.linalg.norm(v))
        cos_a = float(v @ pose.axis_ned) / speed if speed > 1e-9 else 1.0
        angle = math.acos(max(-1.0, min(1.0, cos_a)))
        hull = math.nan if yaw_rad is None else abs(math.remainder(yaw_rad - pose.yaw_rad,
                                                                   2.0 * math.pi))
        R, rh = self.dock.mouth_radius_m, self.hull_radius_m
        if offset > R + rh:
            outcome, reason = Outcome.MISSED, "passed outside the mouth"
        elif offset > R - rh:
            outcome, reason = Outcome.COLLISION, "hull struck the mouth rim"
        elif angle > self.max_angle_rad:
            outcome, reason = Outcome.COLLISION, "approach steeper than the funnel"
        elif hull > self.max_angle_rad:
            outcome, reason = Outcome.COLLISION, "hull yawed past the funnel wall"
        elif speed > self.max_entry_speed_mps:
            outcome, reason = Outcome.COLLISION, "entry faster than the maximum"
        else:
            outcome, reason = Outcome.DOCKED, "entered the funnel"
        crossing = pose.mouth_ned_m + rel
        return self._result(outcome, t_s, offset, math.degrees(angle), speed=speed,
                            reason=reason, crossing=(float(crossing[0]), float(crossing[1]),
                                                     float(crossing[2])),
                            hull_yaw_deg=math.degrees(hull))

    def _result(self, outcome: Outcome, t_s: float, offset: float, angle_deg: float, *,
                speed: float, reason: str, crossing: tuple[float, float, float] | None,
                hull_yaw_deg: float = math.nan) -> DockResult:
        return DockResult(outcome, t_s, offset, angle_deg, speed, reason, crossing,
                          self._closest_m, self.dock.mouth_radius_m, self.hull_radius_m,
                          math.degrees(self.max_angle_rad), self.max_entry_speed_mps,
                          hull_yaw_deg, self.nose_m)

    def timeout(self, t_s: float) -> DockResult:
        """The verdict when time runs out before any crossing: the crossing's figures
        (mouth offset, approach angle, speed) are unknown, null in the result JSON;
        ``closest_approach_m`` says how near the mouth the vehicle came."""
        if self.result is not None:
            return self.result
        if self.misses:  # the last attempt missed and none came after it
            self.result = self.misses[-1]
            return self.result
        self.result = self._result(Outcome.TIMEOUT, t_s, math.nan, math.nan, speed=math.nan,
                                   reason="no crossing of the mouth plane in time",
                                   crossing=None)
        return self.result
