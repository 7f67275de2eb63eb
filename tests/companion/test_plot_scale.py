"""The 3-D panels' scale: true across, the vertical stretched only when flat."""

from __future__ import annotations

import numpy as np

from companion.plot_scale import MAX_STRETCH, box_aspect


def test_a_sphere_stays_a_sphere_across_and_a_flat_path_is_stretched_and_said() -> None:
    # 100 m north, 20 m east, a sphere of radius 8 reaching 16 m of depth range: true
    # scale across, and 16 m is not under a quarter of 100 m by a factor of 2: no stretch
    path = np.array([[0.0, 0.0, 5.0], [100.0, 20.0, 9.0]])
    aspect, stretch = box_aspect([path], [((50.0, 10.0, 6.0), 8.0)])
    assert aspect[:2] == (20.0, 100.0) and stretch == 1
    # a level path 200 m long: 1 m deep at least, stretched to the limit
    level = np.array([[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]])
    aspect, stretch = box_aspect([level], [])
    assert stretch == MAX_STRETCH and aspect == (1.0, 200.0, float(MAX_STRETCH))
    # a 40 m dive over 100 m: no stretch
    dive = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 40.0]])
    assert box_aspect([dive], [])[1] == 1  # type: ignore[index]
    assert box_aspect([np.zeros((0, 3))], []) is None  # nothing to hold
