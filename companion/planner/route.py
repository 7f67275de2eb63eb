"""A coarse initial route around the no-fly zones: the start that finds the good basin.

A small visibility graph: the start, a lead-out point ahead of the vehicle, points around
every no-fly sphere (a horizontal ring, and above and below where the depth limits allow),
and the dock's approach corridor (a point ``approach_length`` out along the dock axis and
one a turning radius further). Dijkstra over the segments that clear every grown sphere
gives the shortest polyline; the planner fits the reference functions to it. With
``[planner].cone_entry = "off-axis"`` the route may instead run straight into the mouth
from an entry point off the cone's axis (:mod:`companion.planner.cone_entry`), where that
is shorter.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from companion.planner.cone_entry import best_entry, entry_points
from companion.planner.dubins import shortest_path
from companion.planner.problem import DockingProblem
from companion.planner.segments import pairs_clear, segment_clear

RING_POINTS = 8
RING_ELEVATIONS = np.radians([0.0, 30.0, -30.0, 60.0, -60.0])
ROUTE_CLEARANCE_M = 0.3
DEPTH_ROOM_M = 0.3
TURN_RADIUS_FACTOR = 1.3
MAX_CORNER = np.radians(60.0)
STEP = np.radians(50.0)  # segments of the route clear every grown sphere by this much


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


@lru_cache(maxsize=32)
def _upper_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(n, 1)`` (the pairs i < j, row by row), cached read-only: a route of
    3 spheres has 131 points and 8,515 pairs, and the indices cost as much to build as
    the graph search."""
    ii, jj = np.triu_indices(n, 1)
    ii.setflags(write=False)
    jj.setflags(write=False)
    return ii, jj


def _distances(nodes: np.ndarray, src: int, centers: np.ndarray, radii: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The graph's shortest clear distances from ``src`` to every node and the
    predecessors along them (Dijkstra), shapes (N,) and (N,)."""
    n = nodes.shape[0]
    ii, jj = _upper_pairs(n)
    clear = pairs_clear(nodes, ii, jj, centers, radii)
    ic, jc = ii[clear], jj[clear]
    length = np.linalg.norm(nodes[ic] - nodes[jc], axis=1)
    # the edges are sorted by row already: the CSR arrays directly, not through COO
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(ic, minlength=n), out=indptr[1:])
    graph = csr_matrix((length, jc.astype(np.int32), indptr), shape=(n, n))
    dist, prev = dijkstra(graph, directed=False, indices=src, return_predecessors=True)
    return dist, prev


def _path(dist: np.ndarray, prev: np.ndarray, src: int, dst: int) -> list[int] | None:
    """Indices of the shortest clear polyline from ``src`` to ``dst``, None if there is
    none (from :func:`_distances`)."""
    if not np.isfinite(dist[dst]):
        return None
    path = [dst]
    while path[-1] != src:
        path.append(int(prev[path[-1]]))
    return path[::-1]


def _grown_m(problem: DockingProblem) -> np.ndarray:
    """The no-fly spheres' radii grown by ``ROUTE_CLEARANCE_M``, shape (K,)."""
    return problem.sphere_radii_m + ROUTE_CLEARANCE_M


def _ends(problem: DockingProblem) -> tuple[list[np.ndarray], list[np.ndarray], float]:
    """The route's fixed ends: the head (the start, and the lead-out point ahead of it when
    that leg is clear), the tail (the corridor: a point a turning radius before the approach
    point when that leg is clear and within the depth limits, the approach point
    ``approach_length`` out, the mouth), and the turning radius (m)."""
    p0, pf = problem.start_position, problem.end_position
    v0 = problem.start_velocity
    axis = problem.dock.axis_ned
    lim = problem.limits
    turn_radius_m = max(float(np.linalg.norm(v0)), lim.surge_min_mps) / lim.yaw_rate_max_rad_s
    lead_out = p0 + v0 / max(np.linalg.norm(v0), 1e-6) * turn_radius_m
    approach = pf - axis * problem.dock.approach_length_m
    pre_approach = approach - axis * turn_radius_m
    centers, grown = problem.sphere_centers_ned_m, _grown_m(problem)
    head = [p0]
    if segment_clear(p0[None], lead_out[None], centers, grown)[0]:
        head.append(lead_out)
    tail = [approach, pf]
    if segment_clear(pre_approach[None], approach[None], centers, grown)[0] and (
            lim.depth_min_m <= pre_approach[2] <= lim.depth_max_m):
        tail.insert(0, pre_approach)
    return head, tail, turn_radius_m


def _bounded_turn_radius_m(problem: DockingProblem, turn_radius_m: float) -> float:
    """The radius of the bounded turns: ``TURN_RADIUS_FACTOR`` times the turning radius,
    plus as much again of the current's drift (turning round in a current, the ground
    track's circle is the current's speed wider). Summed in this order, as the stand-off
    point's turns always were: regrouped, a last-bit difference changed 23 of 713 plans
    (one feasible stand-off start became infeasible)."""
    drift_m = float(np.linalg.norm(problem.current_ned_mps)) / problem.limits.yaw_rate_max_rad_s
    return TURN_RADIUS_FACTOR * turn_radius_m + TURN_RADIUS_FACTOR * drift_m


def initial_route(problem: DockingProblem) -> np.ndarray:
    """The polyline the planner starts from, shape (M, 3), start first, dock mouth last.

    Without a clear route through the graph, the straight corridor (start, lead-out,
    approach points, mouth) is returned: the optimiser then reports what it cannot meet.
    """
    if _in_the_corridor(problem):  # already on the way in: straight to the mouth
        return np.vstack([problem.start_position, problem.end_position])
    head, tail, turn_radius_m = _ends(problem)
    nodes = np.vstack([head[-1][None], _waypoints(problem), tail[0][None]])
    dist, prev = _distances(nodes, 0, problem.sphere_centers_ned_m, _grown_m(problem))
    path = _path(dist, prev, 0, nodes.shape[0] - 1)
    middle = nodes[path[1:-1]] if path is not None else np.zeros((0, 3))
    if middle.shape[0] == 0:
        turn_round = _turn_round(problem, head, tail,
                                 _bounded_turn_radius_m(problem, turn_radius_m))
        if turn_round is not None:
            return turn_round
    radius_m = TURN_RADIUS_FACTOR * turn_radius_m
    route = np.vstack([np.array(head), middle, np.array(tail)])
    # where the route leaves the corridor, seen backwards from the mouth: against the axis
    leave = -problem.dock.axis_ned
    if problem.options.cone_entry == "off-axis":
        entered = _via_entry(problem, nodes, dist, prev, head)
        if entered is not None and (path is None or _length_m(entered) < _length_m(route)):
            route, tail = entered, [entered[-2], entered[-1]]
            last = entered[-1] - entered[-2]
            leave = -last / np.linalg.norm(last)  # against the straight into the mouth
    route = _turn_in(route, 1, problem.start_velocity, radius_m)
    # the same at the dock end, seen backwards
    back = _turn_in(route[::-1], len(tail) - 1, leave, radius_m)
    return back[::-1]


def _via_entry(problem: DockingProblem, nodes: np.ndarray, dist: np.ndarray,
               prev: np.ndarray, head: list[np.ndarray]) -> np.ndarray | None:
    """The route into the mouth through the best entry point off the cone's axis
    (:mod:`companion.planner.cone_entry`), shape (M, 3), None when there is none."""
    entries = entry_points(problem, ROUTE_CLEARANCE_M, DEPTH_ROOM_M)
    found = best_entry(problem, nodes, dist, entries, ROUTE_CLEARANCE_M)
    if found is None:
        return None
    node, k = found
    path = _path(dist, prev, 0, node)
    assert path is not None  # best_entry leaves from nodes the graph reached
    return np.vstack([np.array(head), nodes[path[1:]], entries[k][None],
                      problem.end_position[None]])


def bounded_turn_route(problem: DockingProblem) -> np.ndarray | None:
    """The shortest bounded turns from the start's pose onto the corridor heading along the
    dock axis (:func:`shortest_path`), then the corridor: shape (M, 3). None when there are
    none to fly (:func:`_turns_onto`, or a start in the corridor already). The planner's
    retry when the graph's route led to no feasible plan: a dock 20-35 m away that the
    vehicle must turn to (one 22 m off its beam, no zone near) has no room for the graph
    route's lead-out and turn-ins, and was infeasible. The turns end at the corridor's
    outer point or at the approach point itself, whichever route is shorter: with the
    lead-out past the outer point (a start at 2 m/s 18 m before the approach point), the
    turns onto the outer point were a loop (144 m of route against 33 m)."""
    if _in_the_corridor(problem):
        return None
    _, tail, turn_radius_m = _ends(problem)
    radius_m = _bounded_turn_radius_m(problem, turn_radius_m)
    routes = [_turns_onto(problem, tail, radius_m)]
    if len(tail) > 2:  # onto the approach point itself, without the straight before it
        routes.append(_turns_onto(problem, tail[1:], radius_m))
    found = [r for r in routes if r is not None]
    return min(found, key=_length_m) if found else None


def _length_m(route: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())


def _level_enough(problem: DockingProblem) -> bool:
    """Whether the start's velocity and the dock axis have a horizontal direction (the
    bounded turns are drawn in the horizontal plane)."""
    v0, axis = problem.start_velocity, problem.dock.axis_ned
    return bool(np.hypot(v0[0], v0[1]) >= 1e-6 and np.hypot(axis[0], axis[1]) >= 1e-6)


def _turns_onto(problem: DockingProblem, tail: list[np.ndarray], radius_m: float
                ) -> np.ndarray | None:
    """The turns from the start's pose onto ``tail[0]`` heading along the dock axis, then
    the rest of ``tail``. None when there are none to fly: a vertical start velocity or
    dock axis, or turns that cut a grown zone or leave the depth limits."""
    if not _level_enough(problem):
        return None
    _, turns = shortest_path(problem.start_position, problem.start_velocity[:2], tail[0],
                             problem.dock.axis_ned[:2], radius_m)
    route = np.vstack([turns, np.array(tail[1:])])
    lim = problem.limits
    if not segment_clear(route[:-1], route[1:], problem.sphere_centers_ned_m,
                         _grown_m(problem)).all() or (
            not lim.depth_min_m <= float(route[:, 2].min())) or (
            float(route[:, 2].max()) > lim.depth_max_m):
        return None
    return route


def _turn_round(problem: DockingProblem, head: list[np.ndarray], tail: list[np.ndarray],
                radius_m: float) -> np.ndarray | None:
    """The route when the start is close to the corridor's outer end but heading away from
    it (a retry's stand-off point): :func:`_turns_onto` the corridor. None when the
    turn-ins can do it: the leg between lead-out and corridor is longer than a turn's
    diameter or turns less than ``MAX_CORNER`` from the start's and the axis' headings; or
    when there are no turns to fly (:func:`_turns_onto`).

    There :func:`_turn_in` finds no room for its arc and the route folded onto itself: from
    the stand-off point heading straight away the plan was 52 s, 0.1 deg off it 268 s, and
    0.01 m off the axis 291 s, for a dock 15 m away."""
    if not _level_enough(problem):
        return None
    v0 = problem.start_velocity
    axis = problem.dock.axis_ned
    leg = (tail[0] - head[-1])[:2]
    length = float(np.linalg.norm(leg))
    if length >= 2.0 * radius_m:
        return None
    cos_max = float(np.cos(MAX_CORNER))
    h0 = v0[:2] / np.linalg.norm(v0[:2])
    ha = axis[:2] / np.linalg.norm(axis[:2])
    if length > 1e-6 and leg @ h0 > cos_max * length and leg @ ha > cos_max * length:
        return None
    return _turns_onto(problem, tail, radius_m)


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
