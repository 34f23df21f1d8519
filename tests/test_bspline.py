"""Tests for solver.bspline (clamped cubic B-splines, paper eqs. 1-6) against scipy.interpolate."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from solver.bspline import DEGREE, basis_matrix, clamped_knots, fit_control_points

CASES = [(4, None), (5, None), (8, None), (13, None), (7, [0.1, 0.15, 0.6]), (6, [0.7, 0.9])]


def sample_s(knots):
    interior = np.unique(knots[(knots > 0) & (knots < 1)])
    return np.unique(np.concatenate([[0.0, 1.0, 1e-9, 1 - 1e-9], interior,
                                     np.random.default_rng(5).uniform(0, 1, 97)]))


def test_clamped_knots_structure():
    for n_ctrl, bp in CASES:
        t = clamped_knots(n_ctrl, breakpoints=bp)
        assert len(t) == n_ctrl + DEGREE + 1                  # m + 1 = n + p + 2 (eq. 4)
        np.testing.assert_array_equal(t[:4], 0.0)
        np.testing.assert_array_equal(t[-4:], 1.0)
        assert np.all(np.diff(t) >= 0)
        if bp is None and n_ctrl > 4:
            np.testing.assert_allclose(np.diff(t[3:-3]), 1.0 / (n_ctrl - 3), rtol=1e-12)
        elif bp is not None:
            np.testing.assert_array_equal(t[4:-4], bp)


def test_clamped_knots_rejects_bad_input():
    with pytest.raises(ValueError):
        clamped_knots(3)
    with pytest.raises(ValueError):
        clamped_knots(6, breakpoints=[0.5])                  # wrong count
    with pytest.raises(ValueError):
        clamped_knots(6, breakpoints=[0.6, 0.4])             # not increasing
    with pytest.raises(ValueError):
        clamped_knots(6, breakpoints=[0.0, 0.4])             # not interior
    with pytest.raises(ValueError):
        clamped_knots(6, breakpoints=[0.4, 1.0])


@pytest.mark.parametrize("n_ctrl, bp", CASES)
@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_basis_matrix_matches_scipy(n_ctrl, bp, deriv):
    t = clamped_knots(n_ctrl, breakpoints=bp)
    s = sample_s(t)
    B = basis_matrix(t, s, deriv)
    assert B.shape == (len(s), n_ctrl)
    P = np.random.default_rng(n_ctrl + deriv).standard_normal((n_ctrl, 3))
    spl = BSpline(t, P, DEGREE)
    ref = spl.derivative(deriv)(s) if deriv else spl(s)
    np.testing.assert_allclose(B @ P, ref, rtol=1e-11, atol=1e-11 * max(1.0, np.max(np.abs(ref))))
    # each basis function on its own
    for j in range(n_ctrl):
        e = np.zeros(n_ctrl); e[j] = 1.0
        bj = BSpline(t, e, DEGREE)
        refj = bj.derivative(deriv)(s) if deriv else bj(s)
        np.testing.assert_allclose(B[:, j], refj, atol=1e-10 * max(1.0, np.max(np.abs(refj))))


@pytest.mark.parametrize("n_ctrl, bp", CASES)
def test_third_derivative_matches_scipy_and_higher_vanish(n_ctrl, bp):
    t = clamped_knots(n_ctrl, breakpoints=bp)
    knots = np.unique(t)
    s = np.random.default_rng(1).uniform(0, 1, 50)
    s = s[np.min(np.abs(s[:, None] - knots[None, :]), axis=1) > 1e-6]   # piecewise constant: skip knots
    P = np.random.default_rng(2).standard_normal(n_ctrl)
    np.testing.assert_allclose(basis_matrix(t, s, 3) @ P, BSpline(t, P, DEGREE).derivative(3)(s),
                               rtol=1e-10, atol=1e-8)
    np.testing.assert_array_equal(basis_matrix(t, s, 4), 0.0)


@pytest.mark.parametrize("n_ctrl, bp", CASES)
def test_partition_of_unity_nonnegativity_local_support(n_ctrl, bp):
    t = clamped_knots(n_ctrl, breakpoints=bp)
    s = sample_s(t)
    B0 = basis_matrix(t, s, 0)
    np.testing.assert_allclose(B0.sum(axis=1), 1.0, atol=1e-14)
    assert np.all(B0 >= -1e-15)
    assert np.all((np.abs(B0) > 0).sum(axis=1) <= DEGREE + 1)
    for d in (1, 2):  # derivatives of a constant vanish
        np.testing.assert_allclose(basis_matrix(t, s, d).sum(axis=1), 0.0, atol=1e-9)
    # N_j vanishes outside [t_j, t_{j+4}]
    for j in range(n_ctrl):
        outside = (s < t[j]) | (s > t[j + DEGREE + 1])
        assert np.all(B0[outside, j] == 0.0)


@pytest.mark.parametrize("n_ctrl, bp", CASES)
def test_clamped_ends_interpolate_and_end_slopes(n_ctrl, bp):
    t = clamped_knots(n_ctrl, breakpoints=bp)
    P = np.random.default_rng(7).standard_normal((n_ctrl, 2))
    q = basis_matrix(t, [0.0, 1.0], 0) @ P
    np.testing.assert_allclose(q[0], P[0], atol=1e-15)
    np.testing.assert_allclose(q[1], P[-1], atol=1e-15)
    dq = basis_matrix(t, [0.0, 1.0], 1) @ P
    np.testing.assert_allclose(dq[0], 3 * (P[1] - P[0]) / (t[4] - t[1]), rtol=1e-12)
    np.testing.assert_allclose(dq[1], 3 * (P[-1] - P[-2]) / (t[-2] - t[-5]), rtol=1e-12)


@pytest.mark.parametrize("n_ctrl, bp", CASES)
def test_derivatives_match_finite_differences(n_ctrl, bp):
    t = clamped_knots(n_ctrl, breakpoints=bp)
    P = np.random.default_rng(9).standard_normal(n_ctrl)
    s = np.linspace(0.01, 0.99, 41)
    h = 1e-6
    q = lambda x: basis_matrix(t, x, 0) @ P
    dq = lambda x: basis_matrix(t, x, 1) @ P
    fd1 = (q(s + h) - q(s - h)) / (2 * h)
    fd2 = (dq(s + h) - dq(s - h)) / (2 * h)       # O(h) error at knots, where the third derivative jumps
    np.testing.assert_allclose(dq(s), fd1, atol=1e-7 * np.max(np.abs(fd1)))
    np.testing.assert_allclose(basis_matrix(t, s, 2) @ P, fd2, atol=1e-5 * np.max(np.abs(fd2)))


@pytest.mark.parametrize("n_ctrl, bp", CASES)
def test_fit_reproduces_cubic_polynomials_exactly(n_ctrl, bp):
    t = clamped_knots(n_ctrl, breakpoints=bp)
    s = np.linspace(0, 1, 3 * n_ctrl)
    coeffs = np.array([[0.3, -1.2, 2.5, -0.7], [1.0, 0.0, 0.0, 4.0]])   # two series
    poly = lambda x, d=0: np.column_stack([np.polyval(np.polyder(c, d) if d else c, x) for c in coeffs])
    P = fit_control_points(t, s, poly(s))
    assert P.shape == (n_ctrl, 2)
    x = np.linspace(0, 1, 77)
    for d in (0, 1, 2):
        np.testing.assert_allclose(basis_matrix(t, x, d) @ P, poly(x, d), atol=1e-10)


def test_fit_interpolates_with_as_many_samples_as_control_points():
    n = 9
    t = clamped_knots(n)
    s = np.linspace(0, 1, n)
    v = np.sin(3 * s)
    P = fit_control_points(t, s, v[:, None])
    np.testing.assert_allclose(basis_matrix(t, s) @ P, v[:, None], atol=1e-12)


def test_parameter_outside_unit_interval_rejected():
    t = clamped_knots(6)
    with pytest.raises(ValueError):
        basis_matrix(t, [-0.01])
    with pytest.raises(ValueError):
        basis_matrix(t, [1.01])
    # roundoff just outside is clipped, not extrapolated
    np.testing.assert_allclose(basis_matrix(t, [1 + 1e-13]), basis_matrix(t, [1.0]), atol=0)
    np.testing.assert_allclose(basis_matrix(t, [-1e-13]), basis_matrix(t, [0.0]), atol=0)


def test_scalar_parameter_gives_one_row():
    t = clamped_knots(5)
    assert basis_matrix(t, 0.5).shape == (1, 5)
