"""A coarse initial route around the no-fly zones: the start that finds the good basin.

A small visibility graph: the start, a lead-out point ahead of the vehicle, points around
every no-fly sphere (a horizontal ring, and above and below where the depth limits allow),
and the two ways into the dock's approach cone: down its axis (a point ``approach_length``
out and one a turning radius further), or straight to the mouth from one of the entry points
``approach_length`` out at ``ENTRY_SHARE`` of the cone's half-angle off the axis. Dijkstra
over the segments that clear every grown sphere (and, into an entry point, keep to the cone
and turn little onto the straight to the mouth) gives the shortest polyline; the planner
fits the reference functions to it.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from companion.planner.constraints import OPTIMISE, cone_violation
from companion.planner.dubins import shortest_path
from companion.planner.problem import DockingProblem

RING_POINTS = 8
RING_ELEVATIONS = np.radians([0.0, 30.0, -30.0, 60.0, -60.0])
ROUTE_CLEARANCE_M = 0.3
DEPTH_ROOM_M = 0.3
TURN_RADIUS_FACTOR = 1.3
MAX_CORNER = np.radians(60.0)
STEP = np.radians(50.0)  # segments of the route clear every grown sphere by this much
# The entry points into the approach cone lie this share of its half-angle off the axis, in
# ENTRY_DIRECTIONS directions round it. The minimum-time path enters the cone at its edge
# and flies straight to the mouth (the paper scenario's idvd-kinematics optimum, at 15.6 of
# the 20 deg); a route held to the axis until approach_length out cut no corner there.
# Measured against the axis alone (shares 0.3, 0.5 and 0.7 tried; with ENTRY_CORNER_MAX):
# the paper plan 48.07 -> 47.76 s; the robustness suites, seeds 7 / 11, flight over the
# straight-line bound p90 1.565 -> 1.538 / 1.562 -> 1.538, paired mean -0.15 / -0.46 %,
# 22 / 23 plans shorter by more than 1 % and 15 / 19 longer.
ENTRY_SHARE = 0.7
ENTRY_DIRECTIONS = 8
# A leg into an entry point turns at most this much onto the straight into the mouth: a
# route that turns more there needs the axis' room to line up (a dock turned round from the
# start, entered at a 54 deg corner 15 m out, flew 142 s instead of 97 s). 20 and 30 deg
# tried: over the two suites, 30 gave the shorter plans.
ENTRY_CORNER_MAX = np.radians(30.0)
ENTRY_SAMPLES = 12  # points along a segment into an entry point checked against the cone


def segment_clear(a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray
                  ) -> np.ndarray:
    """Whether each segment a[i]-b[i] (shapes (M, 3)) misses every sphere, shape (M,)."""
    if radii.size == 0:
        return np.ones(a.shape[0], dtype=bool)
    d = b - a
    dd = np.maximum(np.einsum("md,md->m", d, d), 1e-12)[:, None]
    rel = centers[None, :, :] - a[:, None, :]  # (M, K, 3)
    rd = np.einsum("mkd,md->mk", rel, d)
    f = np.clip(rd / dd, 0.0, 1.0)
    dist2 = np.einsum("mkd,mkd->mk", rel, rel) - 2.0 * f * rd + f * f * dd
    return np.all(dist2 > (radii * radii)[None, :], axis=1)


def _waypoints(problem: DockingProblem) -> np.ndarray:
    """Points around every sphere: rings whose chords clear the sphere, horizontal and
    tilted 30 and 60 degrees up and down, and the points straight above and below."""
    lim = problem.limits
    pts = []
    angles = np.linspace(0.0, 2.0 * np.pi, RING_POINTS, endpoint=False)
    for c, r in zip(problem.sphere_centers_ned_m, problem.sphere_radii_m, strict=True):
        rr = (r + ROUTE_CLEARANCE_M) / np.cos(np.pi / RING_POINTS) + 0.2
        for elevation in RING_ELEVATIONS:
            ce, se = np.cos(elevation), np.sin(elevation)
            pts.append(np.column_stack([c[0] + rr * ce * np.cos(angles),
                                        c[1] + rr * ce * np.sin(angles),
                                        np.full(RING_POINTS, c[2] - rr * se)]))
        # straight above and below, squeezed towards the depth limits where the sphere
        # leaves room between itself and the limit
        top = max(c[2] - rr, lim.depth_min_m + DEPTH_ROOM_M)
        bottom = min(c[2] + rr, lim.depth_max_m - DEPTH_ROOM_M)
        pts.extend(np.array([[c[0], c[1], z]]) for z in (top, bottom)
                   if abs(z - c[2]) >= r + ROUTE_CLEARANCE_M)
    if not pts:
        return np.zeros((0, 3))
    allp = np.vstack(pts)
    ok = (allp[:, 2] >= lim.depth_min_m + DEPTH_ROOM_M) & (
        allp[:, 2] <= lim.depth_max_m - DEPTH_ROOM_M)
    return allp[ok]


def _pairs_clear(nodes: np.ndarray, ii: np.ndarray, jj: np.ndarray, centers: np.ndarray,
                 radii: np.ndarray) -> np.ndarray:
    """:func:`segment_clear` of the segments ``nodes[ii]``-``nodes[jj]`` (shape (M,)), from
    the nodes' dot products with each other and with the centres: no (M, K, 3) array."""
    if radii.size == 0:
        return np.ones(ii.size, dtype=bool)
    gram = nodes @ nodes.T  # (N, N)
    nc = nodes @ centers.T  # (N, K)
    sq = np.diag(gram)
    cc = np.einsum("kd,kd->k", centers, centers)
    dd = np.maximum(sq[ii] + sq[jj] - 2.0 * gram[ii, jj], 1e-12)[:, None]
    # (c - a).(b - a) and |c - a|^2 for a = nodes[ii], b = nodes[jj]
    rd = nc[jj] - nc[ii] - (gram[ii, jj] - sq[ii])[:, None]
    rel2 = cc[None, :] - 2.0 * nc[ii] + sq[ii][:, None]
    f = np.clip(rd / dd, 0.0, 1.0)
    dist2 = rel2 - 2.0 * f * rd + f * f * dd
    return np.all(dist2 > (radii * radii)[None, :], axis=1)


def initial_route(problem: DockingProblem) -> np.ndarray:
    """The polyline the planner starts from, shape (M, 3), start first, dock mouth last.

    Without a clear route through the graph, the straight corridor (start, lead-out,
    approach points, mouth) is returned: the optimiser then reports what it cannot meet.
    """
    p0, pf = problem.start_position, problem.end_position
    v0 = problem.start_velocity
    axis = problem.dock.axis_ned
    lim = problem.limits
    turn_radius = max(float(np.linalg.norm(v0)), lim.surge_min_mps) / lim.yaw_rate_max_rad_s
    lead_out = p0 + v0 / max(np.linalg.norm(v0), 1e-6) * turn_radius
    approach = pf - axis * problem.dock.approach_length_m
    pre_approach = approach - axis * turn_radius
    centers, radii = problem.sphere_centers_ned_m, problem.sphere_radii_m
    grown = radii + ROUTE_CLEARANCE_M
    if _in_the_corridor(problem):  # already on the way in: straight to the mouth
        return np.vstack([p0, pf])
    head = [p0]
    if segment_clear(p0[None], lead_out[None], centers, grown)[0]:
        head.append(lead_out)
    tail = [approach, pf]
    if segment_clear(pre_approach[None], approach[None], centers, grown)[0] and (
            lim.depth_min_m <= pre_approach[2] <= lim.depth_max_m):
        tail.insert(0, pre_approach)
    entries = _entry_points(problem)
    nodes = np.vstack([head[-1][None], _waypoints(problem), tail[0][None]])
    via_axis, via_entry = _shortest(nodes, entries, centers, grown, problem)
    middle = nodes[via_axis[1:-1]] if via_axis is not None else np.zeros((0, 3))
    radius = TURN_RADIUS_FACTOR * turn_radius
    if middle.shape[0] == 0:
        # turning round in a current, the ground track's circle is the current's speed wider
        drift = float(np.linalg.norm(problem.current_ned_mps)) / lim.yaw_rate_max_rad_s
        turn_round = _turn_round(problem, head, tail, radius + TURN_RADIUS_FACTOR * drift)
        if turn_round is not None:
            return turn_round
    route = np.vstack([np.array(head), middle, np.array(tail)])
    if via_entry is not None:
        k, path = via_entry
        entry_route = np.vstack([np.array(head), nodes[path[1:]], entries[k][None], pf[None]])
        if via_axis is None or _length(entry_route) < _length(route):
            route, tail = entry_route, [entries[k], pf]
    route = _turn_in(route, 1, v0, radius)
    # the same at the dock end, seen backwards: leave the cone against the last leg
    last = tail[-1] - tail[-2]
    back = _turn_in(route[::-1], len(tail) - 1, -last / np.linalg.norm(last), radius)
    return back[::-1]


def _length(route: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())


def _entry_points(problem: DockingProblem) -> np.ndarray:
    """The entry points into the approach cone, shape (E, 3): ``approach_length`` from the
    mouth, ``ENTRY_SHARE`` of the half-angle off the axis, within the depth limits and with
    a clear straight leg to the mouth."""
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
    ok = (pts[:, 2] >= lim.depth_min_m + DEPTH_ROOM_M) & (
        pts[:, 2] <= lim.depth_max_m - DEPTH_ROOM_M)
    pf = np.broadcast_to(problem.end_position, pts.shape)
    ok &= segment_clear(pts, pf, problem.sphere_centers_ned_m,
                        problem.sphere_radii_m + ROUTE_CLEARANCE_M)
    return pts[ok]


def _into_the_cone(problem: DockingProblem, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each segment a[i]-b[i] (shapes (M, 3)) keeps to the optimiser's approach
    cone where it passes within ``approach_length`` of the mouth, at ``ENTRY_SAMPLES``
    points, shape (M,)."""
    f = np.linspace(0.0, 1.0, ENTRY_SAMPLES)[:, None, None]
    pts = a[None] * (1.0 - f) + b[None] * f
    cut = cone_violation(problem, pts, OPTIMISE.cone_factor)
    return np.asarray(cut.max(axis=0) <= 0.0)


def _shortest(nodes: np.ndarray, entries: np.ndarray, centers: np.ndarray,
              radii: np.ndarray, problem: DockingProblem
              ) -> tuple[list[int] | None, tuple[int, list[int]] | None]:
    """The shortest clear polylines from ``nodes[0]``: to the last node (indices), and to
    the mouth through an entry point (the entry's index and the path's node indices). An
    entry point ends a path: no path passes through one, and a leg into one turns at most
    ``ENTRY_CORNER_MAX`` onto the straight to the mouth and keeps to the cone."""
    n, m = nodes.shape[0], entries.shape[0]
    ii, jj = np.triu_indices(n, 1)
    clear = _pairs_clear(nodes, ii, jj, centers, radii)
    rows, cols = [ii[clear], jj[clear]], [jj[clear], ii[clear]]
    if m:
        src = np.repeat(np.arange(n), m)
        dst = np.tile(np.arange(m), n)
        into = entries[dst] - nodes[src]
        last = problem.end_position - entries[dst]
        ok = np.einsum("md,md->m", into, last) >= np.cos(ENTRY_CORNER_MAX) * (
            np.linalg.norm(into, axis=1) * np.linalg.norm(last, axis=1))
        ok[ok] = segment_clear(nodes[src[ok]], entries[dst[ok]], centers, radii)
        ok[ok] = _into_the_cone(problem, nodes[src[ok]], entries[dst[ok]])
        rows.append(src[ok])
        cols.append(dst[ok] + n)
    r, c = np.concatenate(rows), np.concatenate(cols)
    allp = np.vstack([nodes, entries])
    graph = csr_matrix((np.linalg.norm(allp[r] - allp[c], axis=1), (r, c)),
                       shape=(n + m, n + m))
    dist, prev = dijkstra(graph, directed=True, indices=0, return_predecessors=True)

    def back(to: int) -> list[int]:
        path = [to]
        while path[-1] != 0:
            path.append(int(prev[path[-1]]))
        return path[::-1]

    via_axis = back(n - 1) if np.isfinite(dist[n - 1]) else None
    via_entry = None
    if m and np.isfinite(dist[n:]).any():
        k = int(np.argmin(dist[n:]))
        via_entry = (k, back(n + k)[:-1])
    return via_axis, via_entry


def _turn_round(problem: DockingProblem, head: list[np.ndarray], tail: list[np.ndarray],
                radius: float) -> np.ndarray | None:
    """The route when the start is close to the corridor's outer end but heading away from
    it (a retry's stand-off point): the shortest turns from the start's pose to the
    corridor's first point heading along the dock axis (:func:`shortest_path`), then the
    corridor. None when the turn-ins can do it: the leg between lead-out and corridor is
    longer than a turn's diameter or turns less than ``MAX_CORNER`` from the start's and the
    axis' headings; or when the turns cut a grown zone or leave the depth limits.

    There :func:`_turn_in` finds no room for its arc and the route folded onto itself: from
    the stand-off point heading straight away the plan was 52 s, 0.1 deg off it 268 s, and
    0.01 m off the axis 291 s, for a dock 15 m away."""
    v0 = problem.start_velocity
    axis = problem.dock.axis_ned
    if np.hypot(v0[0], v0[1]) < 1e-6 or np.hypot(axis[0], axis[1]) < 1e-6:
        return None
    leg = (tail[0] - head[-1])[:2]
    length = float(np.linalg.norm(leg))
    if length >= 2.0 * radius:
        return None
    cos_max = float(np.cos(MAX_CORNER))
    h0 = v0[:2] / np.linalg.norm(v0[:2])
    ha = axis[:2] / np.linalg.norm(axis[:2])
    if length > 1e-6 and leg @ h0 > cos_max * length and leg @ ha > cos_max * length:
        return None
    _, turns = shortest_path(problem.start_position, v0[:2], tail[0], axis[:2], radius)
    route = np.vstack([turns, np.array(tail[1:])])
    grown = problem.sphere_radii_m + ROUTE_CLEARANCE_M
    lim = problem.limits
    if not segment_clear(route[:-1], route[1:], problem.sphere_centers_ned_m, grown).all() or (
            not lim.depth_min_m <= float(route[:, 2].min())) or (
            float(route[:, 2].max()) > lim.depth_max_m):
        return None
    return route


def _in_the_corridor(problem: DockingProblem) -> bool:
    """Whether the start is in the approach corridor already: within ``approach_length``
    of the mouth, inside the cone, and moving over ground into it within the cone's
    half-angle. A route through the approach point would then turn back to fly the
    corridor again (a dock 6 m ahead was a U-turn, infeasible after 17,000 evaluations)."""
    d = problem.dock
    axis = d.axis_ned
    rel = problem.end_position - problem.start_position  # start to mouth
    along = float(rel @ axis)
    dist = float(np.linalg.norm(rel))
    v = problem.start_velocity
    speed = float(np.linalg.norm(v))
    cos_half = np.cos(0.5 * d.entrance_angle_rad)
    return bool(0.0 < along <= d.approach_length_m and along >= cos_half * dist
                and speed > 0.0 and float(v @ axis) >= cos_half * speed)


def _turn_in(route: np.ndarray, at: int, heading: np.ndarray, radius: float) -> np.ndarray:
    """Insert points on a turning circle after ``route[at]`` while the next leg turns more
    than ``MAX_CORNER`` from ``heading``: a U-turn becomes an arc the reference functions
    can follow, instead of a hairpin."""
    h = np.array([heading[0], heading[1], 0.0])
    if np.linalg.norm(h) < 1e-6 or at + 1 >= route.shape[0]:
        return route
    h /= np.linalg.norm(h)
    p = route[at].copy()
    nxt = route[at + 1]
    leg = nxt - p
    side = np.sign(h[0] * leg[1] - h[1] * leg[0]) or 1.0
    inserted = []
    for _ in range(4):
        leg = nxt - p
        leg_h = np.array([leg[0], leg[1], 0.0])
        if np.linalg.norm(leg_h) < 2.0 * radius or np.dot(leg_h, h) > np.cos(MAX_CORNER) * (
                np.linalg.norm(leg_h)):
            break
        # step STEP radians along the circle on the turning side
        normal = side * np.array([-h[1], h[0], 0.0])
        center = p + normal * radius
        rot = side * STEP
        c, s = np.cos(rot), np.sin(rot)
        rel = p - center
        p = center + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1], 0.0])
        p[2] = route[at][2]
        h = np.array([c * h[0] - s * h[1], s * h[0] + c * h[1], 0.0])
        inserted.append(p.copy())
    if not inserted:
        return route
    return np.vstack([route[: at + 1], np.array(inserted), route[at + 1:]])


def resample_polyline(points: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Points equally spaced by arc length along a polyline, and their arc fraction in
    [0, 1]: shapes (count, 3) and (count,)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.linspace(0.0, 1.0, count)
    target = s * arc[-1]
    out = np.column_stack([np.interp(target, arc, points[:, d]) for d in range(3)])
    return out, s
