"""The shortest path of bounded turn radius between two poses in the horizontal plane.

Dubins' result: between two poses (position and heading) the shortest path whose turns
have at least a given radius is a turn, a straight and a turn (CSC: left or right at each
end, the straight an outer or an inner tangent of the two circles) or, when the poses are
close, three turns (CCC, the middle one the other way). :func:`shortest_path` tries all six
and gives the shortest as a polyline. The initial route uses it to turn round near the
dock (the stand-off point of a retry, heading away from the dock), where the route's
points otherwise folded it onto itself.

Headings are 2-vectors in the (north, east) plane; a turn of ``side`` +1 is anticlockwise
in (north, east) coordinates, -1 clockwise. Depth is linear in the horizontal arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ARC_STEP_RAD = math.radians(30.0)
TAU = 2.0 * math.pi
SAME_POINT_M = 1e-6  # closer points are one in the polyline (a straight of no length)
TOUCH_M = 1e-9  # two circles this near touching touch


def _left(u: np.ndarray) -> np.ndarray:
    """``u`` (2,) turned a quarter anticlockwise."""
    return np.array([-u[1], u[0]])


def _angle(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _sweep(side: int, start: float, end: float) -> float:
    """The turn (rad, in [0, 2 pi)) from the angle ``start`` to ``end`` about a centre, in
    the sense ``side``. A turn within rounding of a whole one is none: ``-1e-16 % 2 pi``
    is 2 pi, a spurious full circle where a path leaves or arrives along a tangent."""
    turn = (side * (end - start)) % TAU
    return 0.0 if turn > TAU - 1e-9 else turn


@dataclass(frozen=True)
class _Arc:
    centre: np.ndarray  # (2,)
    side: int
    start: float  # angle of the first point about the centre (rad)
    sweep: float  # rad, >= 0


def _arc_points(arc: _Arc, radius: float) -> np.ndarray:
    """Points along ``arc`` at most ``ARC_STEP_RAD`` apart, its first excluded, its last
    included: shape (K, 2), K >= 0."""
    if arc.sweep * radius <= SAME_POINT_M:
        return np.zeros((0, 2))
    count = max(1, math.ceil(arc.sweep / ARC_STEP_RAD))
    a = arc.start + arc.side * arc.sweep * np.arange(1, count + 1) / count
    return arc.centre + radius * np.column_stack([np.cos(a), np.sin(a)])


def _csc(a: np.ndarray, u0: np.ndarray, b: np.ndarray, u1: np.ndarray, radius: float, *,
         s0: int, s1: int) -> tuple[float, list[_Arc]] | None:
    c0, c1 = a + s0 * radius * _left(u0), b + s1 * radius * _left(u1)
    gap = c1 - c0
    dist = float(np.linalg.norm(gap))
    if s0 == s1:
        if dist < 1e-9:
            return None
        u = gap / dist
    else:  # the straight crosses between the circles: they must not overlap (circles that
        # touch to within rounding touch: refused, two poses 6e-8 m apart flew a 44 m loop)
        if dist < 2.0 * radius - TOUCH_M:
            return None
        beta = s0 * math.asin(min(2.0 * radius / dist, 1.0))
        g = gap / dist
        cb, sb = math.cos(beta), math.sin(beta)
        u = np.array([cb * g[0] - sb * g[1], sb * g[0] + cb * g[1]])
    q0 = c0 - s0 * radius * _left(u)
    q1 = c1 - s1 * radius * _left(u)
    first = _Arc(c0, s0, _angle(a - c0), _sweep(s0, _angle(a - c0), _angle(q0 - c0)))
    last = _Arc(c1, s1, _angle(q1 - c1), _sweep(s1, _angle(q1 - c1), _angle(b - c1)))
    length = radius * (first.sweep + last.sweep) + float(np.linalg.norm(q1 - q0))
    return length, [first, last]


def _ccc(a: np.ndarray, u0: np.ndarray, b: np.ndarray, u1: np.ndarray, radius: float, *,
         s: int, flip: int) -> tuple[float, list[_Arc]] | None:
    """Turn ``s``, the other way, ``s`` again; ``flip`` picks which of the two middle
    circles (tangent to both end circles) is used."""
    c0, c1 = a + s * radius * _left(u0), b + s * radius * _left(u1)
    gap = c1 - c0
    dist = float(np.linalg.norm(gap))
    if dist < 1e-9 or dist > 4.0 * radius:
        return None
    mid = 0.5 * (c0 + c1)
    h = math.sqrt(max(4.0 * radius * radius - 0.25 * dist * dist, 0.0))
    c2 = mid + flip * h * _left(gap / dist)
    t0 = 0.5 * (c0 + c2)  # where the first circle touches the middle one
    t1 = 0.5 * (c2 + c1)
    first = _Arc(c0, s, _angle(a - c0), _sweep(s, _angle(a - c0), _angle(t0 - c0)))
    middle = _Arc(c2, -s, _angle(t0 - c2), _sweep(-s, _angle(t0 - c2), _angle(t1 - c2)))
    last = _Arc(c1, s, _angle(t1 - c1), _sweep(s, _angle(t1 - c1), _angle(b - c1)))
    length = radius * (first.sweep + middle.sweep + last.sweep)
    return length, [first, middle, last]


def shortest_path(p0: np.ndarray, h0: np.ndarray, p1: np.ndarray, h1: np.ndarray,
                  radius: float) -> tuple[float, np.ndarray]:
    """Length (m, horizontal) and polyline (M, 3) of the shortest path from ``p0`` (3,)
    heading ``h0`` (2,) to ``p1`` heading ``h1`` whose turns have the radius ``radius``
    (CSC or CCC). The polyline starts at ``p0`` and ends at ``p1``, with points along each
    turn at most ``ARC_STEP_RAD`` apart."""
    a, b = p0[:2], p1[:2]
    u0, u1 = h0 / np.linalg.norm(h0), h1 / np.linalg.norm(h1)
    found = [_csc(a, u0, b, u1, radius, s0=s0, s1=s1) for s0 in (1, -1) for s1 in (1, -1)]
    found += [_ccc(a, u0, b, u1, radius, s=s, flip=flip) for s in (1, -1) for flip in (1, -1)]
    paths = [f for f in found if f is not None]
    length, arcs = min(paths, key=lambda f: f[0]) if paths else (0.0, [])
    if length < SAME_POINT_M:  # the same pose seen from above: nothing to fly but the depth
        return length, np.vstack([p0, p1])
    flat = [a[None]]
    last = a
    for arc in arcs:
        start = arc.centre + radius * np.array([math.cos(arc.start), math.sin(arc.start)])
        if float(np.linalg.norm(start - last)) > SAME_POINT_M:  # the end of a straight
            flat.append(start[None])
        points = _arc_points(arc, radius)
        flat.append(points)
        last = points[-1] if points.size else start
    xy = np.vstack(flat)
    if xy.shape[0] == 1 or float(np.linalg.norm(xy[-1] - b)) > SAME_POINT_M:
        xy = np.vstack([xy, b])  # a path ending in a straight
    xy[-1] = b
    arc_m = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    share = arc_m / arc_m[-1] if arc_m[-1] > 0.0 else np.linspace(0.0, 1.0, arc_m.size)
    return length, np.column_stack([xy, p0[2] + share * (p1[2] - p0[2])])
