"""The 3-D path panels' scale: true across, the vertical stretched when flat."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.axes3d import Axes3D

MAX_STRETCH = 10


def box_aspect(paths_ned_m: Sequence[np.ndarray],
               spheres: Sequence[tuple[Sequence[float], float]]
               ) -> tuple[tuple[float, float, float], int] | None:
    """The (east, north, vertical) box aspect of a 3-D panel holding the paths (each
    (N, 3), NED) and the spheres (centre NED, radius), and its vertical stretch: true scale
    across, the vertical stretched (up to ``MAX_STRETCH``) when the depth range is under a
    quarter of the horizontal one, so that a dive shows and a sphere stays a sphere across
    (with matplotlib's default cube, the paper's spheres were tall ellipsoids and the path
    seemed to pass through them). None with nothing to hold."""
    corners = [np.asarray(c, dtype=float) + r * np.array([[1.0, 1.0, 1.0], [-1.0, -1.0, -1.0]])
               for c, r in spheres]
    parts = [np.asarray(p, dtype=float).reshape(-1, 3) for p in (*paths_ned_m, *corners)]
    parts = [p for p in parts if len(p)]
    if not parts:
        return None
    pts = np.vstack(parts)
    span = np.maximum(pts.max(axis=0) - pts.min(axis=0), 1.0)  # a level path: 1 m deep
    across = max(span[0], span[1])
    stretch = min(max(1, int(0.25 * across / span[2])), MAX_STRETCH)
    return (float(span[1]), float(span[0]), float(span[2] * stretch)), stretch


def few_ticks(ax: Axes3D, count: int = 4) -> None:
    """At most ``count`` ticks on each axis of a 3-D panel: more ran into each other on the
    short, stretched vertical."""
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(count))
    ax.tick_params(labelsize="small")
