"""Fitting the reference functions to a given route: a linear least-squares problem.

For a fixed ``tau_f`` the path is linear in the free third derivatives and the harmonic
amplitudes, and the three axes share one matrix, so one small ``lstsq`` per ``tau_f`` fits
the reference functions to any polyline (the initial route, or the rest of the previous
plan when replanning).
"""

from __future__ import annotations

import numpy as np

from companion.planner.kinematics import boundary_vectors, n_params
from companion.planner.problem import DockingProblem
from companion.planner.reference import uniform_basis

RIDGE = 1e-6
SMOOTHING = 1e-3


def fit_to_points(problem: DockingProblem, points: np.ndarray, taus: np.ndarray
                  ) -> np.ndarray:
    """Decision vectors (len(taus), P) whose paths pass closest to ``points`` (M, 3), taken
    at M uniform virtual arguments ``s`` from 0 to 1 (equally spaced along a route), one
    for each ``tau_f`` in ``taus``."""
    harmonics = problem.options.harmonics
    basis = uniform_basis(points.shape[0], harmonics)  # cached
    g0, h0 = basis.G[0], basis.H[0]
    g2, h2 = basis.G[2], basis.H[2]
    free = np.column_stack([g0[:, 3], g0[:, 7], h0])  # (M, 2 + H)
    free2 = np.column_stack([g2[:, 3], g2[:, 7], h2])  # their second derivatives
    theta = np.zeros((taus.size, n_params(harmonics)))
    theta[:, 0] = taus
    b, _ = boundary_vectors(problem, theta)
    b[:, 3] = 0.0
    b[:, 7] = 0.0
    fixed = np.einsum("mk,tkd->tmd", g0, b)  # (T, M, 3)
    fixed2 = np.einsum("mk,tkd->tmd", g2, b)
    # least squares on the route points plus a bending penalty (mean squared p''):
    # the smoothest reference path near the route, not the one through every corner
    mu = SMOOTHING / points.shape[0]
    scale = np.linalg.norm(free, axis=0) + 1e-12
    a, a2 = free / scale, free2 / scale
    gram = a.T @ a + mu * (a2.T @ a2) + RIDGE * np.eye(a.shape[1])
    rhs = a.T @ (points - fixed) - mu * (a2.T @ fixed2)  # (T, 2 + H, 3)
    k = gram.shape[0]
    # one solve for every tau_f: the right-hand sides side by side, (2 + H, 3 T)
    x = np.linalg.solve(gram, rhs.transpose(1, 0, 2).reshape(k, -1)).reshape(k, taus.size, 3)
    x = x.transpose(1, 0, 2) / scale[:, None]  # (T, 2 + H, 3)
    theta[:, 1:4] = x[:, 0]
    theta[:, 4:7] = x[:, 1]
    theta[:, 7:] = x[:, 2:].reshape(taus.size, -1)
    return theta
