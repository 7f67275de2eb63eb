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

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

PI = np.pi
ORDERS = 4  # derivatives 0..3 with respect to s


def _power_terms(s: np.ndarray, degree: int, out: np.ndarray | None = None) -> np.ndarray:
    """d^m/ds^m of [1, s, ..., s^degree] for m = 0..3, shape (ORDERS, len(s), degree + 1)
    (written into ``out`` when given)."""
    powers = np.ones((degree + 1, s.size))
    for k in range(1, degree + 1):
        powers[k] = powers[k - 1] * s
    if out is None:
        out = np.empty((ORDERS, s.size, degree + 1))
    for m in range(ORDERS):
        out[m, :, :m] = 0.0
        for k in range(m, degree + 1):
            out[m, :, k] = math.perm(k, m) * powers[k - m]
    return out


def _sine_terms(s: np.ndarray, multiples: np.ndarray, out: np.ndarray | None = None
                ) -> np.ndarray:
    """d^m/ds^m of sin(k pi s) for each k of ``multiples`` and m = 0..3, shape (ORDERS,
    len(s), len(multiples)): ``w^m`` times sin, cos, -sin, -cos (one sine and one cosine
    per frequency; written into ``out`` when given)."""
    w = PI * np.asarray(multiples, dtype=float)
    ws = s[:, None] * w[None, :]
    sin, cos = np.sin(ws), np.cos(ws)
    if out is None:
        out = np.empty((ORDERS, s.size, w.size))
    for m in range(ORDERS):
        np.multiply(w**m, (sin, cos, -sin, -cos)[m % 4], out=out[m])
    return out


def _base_terms(s: np.ndarray) -> np.ndarray:
    """d^m/ds^m of [1, s, ..., s^5, sin(pi s), sin(2 pi s)], shape (ORDERS, len(s), 8)."""
    out = np.empty((ORDERS, s.size, 8))
    _power_terms(s, 5, out[:, :, :6])
    _sine_terms(s, np.array([1, 2]), out[:, :, 6:])
    return out


@lru_cache(maxsize=16)
def _constants(harmonics: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of eq. 9's matrix (8, 8); the boundary rows the extra harmonics feed
    (their derivatives 0..3 at both ends, (8, harmonics)); the inverse of eq. 11's (6, 6)."""
    ends = _base_terms(np.array([0.0, 1.0]))  # (ORDERS, 2, 8)
    minv = np.linalg.inv(np.concatenate([ends[:, 0], ends[:, 1]]))
    sines = _sine_terms(np.array([0.0, 1.0]), np.arange(3, 3 + harmonics))
    e = np.concatenate([sines[:, 0], sines[:, 1]])
    quint = ends[:3, :, :6]  # value, 1st, 2nd derivative of the quintic at both ends
    qinv = np.linalg.inv(np.concatenate([quint[:, 0], quint[:, 1]]))
    for a in (minv, e, qinv):
        a.setflags(write=False)  # cached: shared by every basis
    return minv, e, qinv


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
    stacked_t: np.ndarray  # [G | H] of orders 0..2, transposed: (3, 8 + harmonics, N)
    ds: np.ndarray  # the steps of s, shape (N - 1,)

    @property
    def harmonics(self) -> int:
        return int(self.H.shape[2])


def basis_at(s: np.ndarray, harmonics: int) -> ReferenceBasis:
    """The reference matrices at arbitrary points ``s`` (shape (N,)) of [0, 1]."""
    s = np.asarray(s, dtype=float)
    n = s.size
    minv, e, qinv = _constants(harmonics)
    base = _base_terms(s)
    # products as one (ORDERS N, k) matrix each, not a stack of small ones
    g = (base.reshape(ORDERS * n, 8) @ minv).reshape(ORDERS, n, 8)
    h = _sine_terms(s, np.arange(3, 3 + harmonics)) - (
        g.reshape(ORDERS * n, 8) @ e).reshape(ORDERS, n, harmonics)
    q = (np.ascontiguousarray(base[:, :, :6]).reshape(ORDERS * n, 6) @ qinv).reshape(
        ORDERS, n, 6)
    # per order, the matrix that maps the coefficients to the nodes, laid out so that
    # ``rows @ stacked_t[order]`` gives each component's (B, N) block directly
    stacked_t = np.ascontiguousarray(np.concatenate([g[:3], h[:3]], axis=2).transpose(0, 2, 1))
    ds = np.diff(s)
    for a in (s, g, h, q, stacked_t, ds):
        a.setflags(write=False)
    return ReferenceBasis(s=s, G=g, H=h, Q=q, stacked_t=stacked_t, ds=ds)


@lru_cache(maxsize=16)
def uniform_basis(nodes: int, harmonics: int) -> ReferenceBasis:
    """The reference matrices on ``nodes`` uniform points of [0, 1] (cached, read-only)."""
    return basis_at(np.linspace(0.0, 1.0, nodes), harmonics)
