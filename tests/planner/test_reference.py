"""The reference functions meet their boundary conditions exactly (eq. 9, 11)."""

from __future__ import annotations

import numpy as np
import pytest

from companion.planner.reference import basis_at, uniform_basis


@pytest.mark.parametrize("harmonics", [0, 2, 5])
def test_path_meets_all_eight_boundary_conditions(harmonics: int) -> None:
    rng = np.random.default_rng(4)
    boundary = rng.normal(0.0, 50.0, size=8)  # x0, x0', x0'', x0''', xf, xf', xf'', xf'''
    amps = rng.normal(0.0, 5.0, size=harmonics)
    b = basis_at(np.array([0.0, 1.0]), harmonics)
    got = np.array([[b.G[m][end] @ boundary + b.H[m][end] @ amps for m in range(4)]
                    for end in (0, 1)]).ravel()
    np.testing.assert_allclose(got, boundary, rtol=0.0, atol=1e-9)


def test_extra_harmonics_change_the_interior() -> None:
    b = basis_at(np.linspace(0.0, 1.0, 11), 2)
    assert np.abs(b.H[0][1:-1]).max() > 0.1  # they shape the path between the ends


def test_quintic_heading_meets_its_six_boundary_conditions() -> None:
    heading = np.array([0.3, -0.2, 0.05, 1.4, 0.0, 0.0])  # psi0, psi0', psi0'', psif, ...
    b = basis_at(np.array([0.0, 1.0]), 0)
    got = np.array([[b.Q[m][end] @ heading for m in range(3)] for end in (0, 1)]).ravel()
    np.testing.assert_allclose(got, heading, rtol=0.0, atol=1e-12)


def test_derivatives_are_consistent_with_the_values() -> None:
    # the s-derivative matrices must be the derivatives of the value matrix
    s = np.linspace(0.0, 1.0, 2001)
    b = basis_at(s, 3)
    coef = np.random.default_rng(1).normal(size=8)
    amps = np.random.default_rng(2).normal(size=3)
    x = b.G[0] @ coef + b.H[0] @ amps
    dx = b.G[1] @ coef + b.H[1] @ amps
    np.testing.assert_allclose(np.gradient(x, s)[5:-5], dx[5:-5], rtol=1e-4, atol=1e-4)


def test_uniform_basis_is_cached_and_read_only() -> None:
    a = uniform_basis(32, 2)
    assert uniform_basis(32, 2) is a
    with pytest.raises(ValueError, match="read-only"):
        a.G[0][0, 0] = 1.0
