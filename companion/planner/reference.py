"""The IDVD reference functions (paper eq. 8, 9, 11), as constant matrices over a grid.

Each position axis is ``x(s) = sum_{k=0..5} a_k s^k + b_1 sin(pi s) + b_2 sin(2 pi s)``
(+ optional extra harmonics ``sin(k pi s)``, k = 3, 4, ..., a named extension) over the
normalised virtual argument ``s in [0, 1]``. The eight base coefficients follow linearly from
the boundary vector ``[x0, x0' tau_f, x0'' tau_f^2, x0''' tau_f^3, xf, ...]`` through the
constant matrix of eq. 9, factored once here. The extra harmonics vanish with their second
derivative at both ends; their first and third derivatives are cancelled through the base
coefficients, so every boundary condition still holds exactly.

Heading (quintic mode) is ``psi(s) = sum_{k=0..5} a_k s^k`` with eq. 11's matrix.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

PI = np.pi
ORDERS = 4  # derivatives 0..3 with respect to s


def _base_terms(s: np.ndarray, order: int) -> np.ndarray:
    """d^order/ds^order of [1, s, ..., s^5, sin(pi s), sin(2 pi s)], shape (len(s), 8)."""
    out = np.zeros((s.size, 8))
    for k in range(6):
        if k >= order:
            coef = np.prod(np.arange(k, k - order, -1)) if order else 1.0
            out[:, k] = coef * s ** (k - order)
    for col, w in ((6, PI), (7, 2.0 * PI)):
        out[:, col] = _sine_derivative(s, w, order)
    return out


def _sine_derivative(s: np.ndarray, w: float, order: int) -> np.ndarray:
    """d^order/ds^order sin(w s)."""
    phase = (order % 4) * (PI / 2.0)
    return w**order * np.sin(w * s + phase)


def _boundary_matrix() -> np.ndarray:
    """Eq. 9: rows = value, 1st, 2nd, 3rd derivative at s=0, then the same at s=1."""
    rows = [_base_terms(np.array([end]), m)[0] for end in (0.0, 1.0) for m in range(ORDERS)]
    return np.array(rows)


def _harmonic_terms(s: np.ndarray, harmonics: int, order: int) -> np.ndarray:
    """d^order/ds^order of sin(k pi s), k = 3 .. 2 + harmonics, shape (len(s), harmonics)."""
    out = np.empty((s.size, harmonics))
    for j in range(harmonics):
        out[:, j] = _sine_derivative(s, (3 + j) * PI, order)
    return out


def _quintic_terms(s: np.ndarray, order: int) -> np.ndarray:
    out = np.zeros((s.size, 6))
    for k in range(order, 6):
        coef = np.prod(np.arange(k, k - order, -1)) if order else 1.0
        out[:, k] = coef * s ** (k - order)
    return out


@dataclass(frozen=True, slots=True)
class ReferenceBasis:
    """Constant matrices mapping boundary vectors to the path over a grid of s.

    ``path[m] = G[m] @ boundary + H[m] @ harmonic_amplitudes`` for derivative order m,
    with ``G`` shape (4, N, 8), ``H`` shape (4, N, harmonics), ``Q`` shape (4, N, 6) for the
    quintic heading (``psi[m] = Q[m] @ heading_boundary``), ``s`` shape (N,).
    """

    s: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    stacked: np.ndarray  # [G | H] for orders 0..2, shape (3 N, 8 + harmonics)

    @property
    def harmonics(self) -> int:
        return int(self.H.shape[2])


def basis_at(s: np.ndarray, harmonics: int) -> ReferenceBasis:
    """The reference matrices at arbitrary points ``s`` (shape (N,)) of [0, 1]."""
    s = np.asarray(s, dtype=float)
    minv = np.linalg.inv(_boundary_matrix())
    # boundary rows that the extra harmonics feed: 1st and 3rd derivative at both ends
    e = np.array([_harmonic_terms(np.array([end]), harmonics, m)[0]
                  for end in (0.0, 1.0) for m in range(ORDERS)]).reshape(8, harmonics)
    g = np.stack([_base_terms(s, m) @ minv for m in range(ORDERS)])
    h = np.stack([_harmonic_terms(s, harmonics, m) for m in range(ORDERS)]) - g @ e
    qrows = np.array([_quintic_terms(np.array([end]), m)[0] for end in (0.0, 1.0)
                      for m in range(3)])
    qinv = np.linalg.inv(qrows)
    q = np.stack([_quintic_terms(s, m) @ qinv for m in range(ORDERS)])
    stacked = np.ascontiguousarray(np.concatenate([g[:3], h[:3]], axis=2).reshape(
        3 * s.size, 8 + harmonics))
    for a in (s, g, h, q, stacked):
        a.setflags(write=False)
    return ReferenceBasis(s=s, G=g, H=h, Q=q, stacked=stacked)


@lru_cache(maxsize=16)
def uniform_basis(nodes: int, harmonics: int) -> ReferenceBasis:
    """The reference matrices on ``nodes`` uniform points of [0, 1] (cached, read-only)."""
    return basis_at(np.linspace(0.0, 1.0, nodes), harmonics)
