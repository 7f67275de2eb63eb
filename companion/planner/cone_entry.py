"""The ways into the approach cone off its axis: ``[planner].cone_entry = "off-axis"``.

The approach constraint (planner.md) asks only that the path keep to the cone within
``approach_length`` of the mouth and end on a course within half the entrance angle. The
minimum-time path therefore enters the cone near its edge and flies almost straight to the
mouth (the paper scenario's idvd-kinematics optimum enters at 15.6 of the 20 deg, and so
does Nelder-Mead's plan, at about 12). The default route (``"axis"``) lines up on the axis
``approach_length`` out instead: measured in the closed loop, the vehicle lags a reference
that curves onto the axis inside the cone, and reaches the mouth further off its centre.
This module gives the graph route the entry points for the other choice.
"""

from __future__ import annotations

import numpy as np

from companion.planner.constraints import OPTIMISE, cone_violation
from companion.planner.problem import DockingProblem
from companion.planner.segments import segment_clear

# The entry points lie this share of the cone's half-angle off its axis, in ENTRY_DIRECTIONS
# directions round it, approach_length from the mouth. Measured on 2026-12-16 against the
# axis alone (shares 0.3, 0.5 and 0.7 tried, with ENTRY_CORNER_MAX): the paper plan
# 48.07 -> 47.76 s, the robustness suites' flight over the straight-line bound p90
# 1.565 -> 1.538 (seed 7) and 1.562 -> 1.538 (seed 11). Again on 2026-12-17, on the planner
# of that day: the same paper plan, p90 1.557 -> 1.537 and 1.592 -> 1.593, 200/200 each.
ENTRY_SHARE = 0.7
ENTRY_DIRECTIONS = 8
# A leg into an entry point turns at most this much onto the straight into the mouth: a
# route that turns more there needs the axis' room to line up (a dock turned round from the
# start, entered at a 54 deg corner 15 m out, flew 142 s instead of 97 s). 20 and 30 deg
# tried: over the two suites, 30 gave the shorter plans.
ENTRY_CORNER_MAX = np.radians(30.0)
ENTRY_SAMPLES = 12  # points along a leg into an entry point checked against the cone


def entry_points(problem: DockingProblem, clearance_m: float, depth_room_m: float
                 ) -> np.ndarray:
    """The entry points, shape (E, 3): ``approach_length`` from the mouth, ``ENTRY_SHARE``
    of the half-angle off the axis, ``depth_room_m`` inside the depth limits, their
    straight leg to the mouth clear of every sphere grown by ``clearance_m``."""
    d, lim = problem.dock, problem.limits
    axis = d.axis_ned
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    beta = ENTRY_SHARE * 0.5 * d.entrance_angle_rad
    phi = np.linspace(0.0, 2.0 * np.pi, ENTRY_DIRECTIONS, endpoint=False)
    out = np.cos(beta) * axis[None] + np.sin(beta) * (
        np.cos(phi)[:, None] * u[None] + np.sin(phi)[:, None] * w[None])
    pts = problem.end_position - d.approach_length_m * out
    ok = (pts[:, 2] >= lim.depth_min_m + depth_room_m) & (
        pts[:, 2] <= lim.depth_max_m - depth_room_m)
    pf = np.broadcast_to(problem.end_position, pts.shape)
    ok &= segment_clear(pts, pf, problem.sphere_centers_ned_m,
                        problem.sphere_radii_m + clearance_m)
    return pts[ok]


def _keeps_to_the_cone(problem: DockingProblem, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each segment a[i]-b[i] (shapes (M, 3)) keeps to the optimiser's approach
    cone where it passes within ``approach_length`` of the mouth, at ``ENTRY_SAMPLES``
    points along it, shape (M,)."""
    f = np.linspace(0.0, 1.0, ENTRY_SAMPLES)[:, None, None]
    pts = a[None] * (1.0 - f) + b[None] * f
    cut = cone_violation(problem, pts, OPTIMISE.cone_factor)
    return np.asarray(cut.max(axis=0) <= 0.0)


def best_entry(problem: DockingProblem, nodes: np.ndarray, dist_m: np.ndarray,
               entries: np.ndarray, clearance_m: float) -> tuple[int, int] | None:
    """The shortest way to the mouth through an entry point: (the graph node the leg into
    the entry leaves from, the entry's index), None when there is none. ``dist_m`` (N,) is
    the graph's distance from the route's start to each node. A leg into an entry point
    clears every sphere grown by ``clearance_m``, keeps to the cone and turns at most
    ``ENTRY_CORNER_MAX`` onto the straight into the mouth; no path passes through one."""
    reached = np.flatnonzero(np.isfinite(dist_m))
    m = entries.shape[0]
    if m == 0 or reached.size == 0:
        return None
    src = np.repeat(reached, m)
    dst = np.tile(np.arange(m), reached.size)
    into = entries[dst] - nodes[src]
    last = problem.end_position - entries[dst]
    ok = np.einsum("md,md->m", into, last) >= np.cos(ENTRY_CORNER_MAX) * (
        np.linalg.norm(into, axis=1) * np.linalg.norm(last, axis=1))
    ok[ok] = segment_clear(nodes[src[ok]], entries[dst[ok]], problem.sphere_centers_ned_m,
                           problem.sphere_radii_m + clearance_m)
    ok[ok] = _keeps_to_the_cone(problem, nodes[src[ok]], entries[dst[ok]])
    if not ok.any():
        return None
    src, dst = src[ok], dst[ok]
    total = dist_m[src] + np.linalg.norm(entries[dst] - nodes[src], axis=1)
    k = int(np.argmin(total))
    return int(src[k]), int(dst[k])
