"""Clamped cubic (degree 3) B-splines on a normalized parameter s in [0, 1] (paper eqs. 1-6).

A joint profile is ``q(s) = sum_i N_{i,3}(s) P_i`` (eq. 1) with the Cox-de Boor recursion (eqs. 2-3) on a
clamped knot vector: the first and last knots have multiplicity 4 (degree + 1), so the curve starts at
the first control point and ends at the last one, as the paper requires.  There are
``m + 1 = n + p + 2`` knots for ``n + 1`` control points (eq. 4).

Time enters only by scaling: for a phase of duration ``T`` and ``s = (t - t0) / T``,
``dq/dt = q'(s) / T`` and ``d2q/dt2 = q''(s) / T**2``.  Because the evaluation parameters ``s`` are
fixed numbers, every value and derivative at the time nodes is a constant matrix times the control
points (:func:`basis_matrix`); the optimizer sees linear maps, which is what makes the transcription
cheap.
"""
from __future__ import annotations

import numpy as np

DEGREE = 3


def clamped_knots(n_ctrl: int, degree: int = DEGREE, breakpoints=None) -> np.ndarray:
    """Clamped knot vector on [0, 1] for ``n_ctrl`` control points.

    Interior knots are uniform unless ``breakpoints`` (strictly increasing interior values in (0, 1),
    ``n_ctrl - degree - 1`` of them) is given.
    """
    n_int = n_ctrl - degree - 1
    if n_int < 0:
        raise ValueError(f"a degree-{degree} B-spline needs at least {degree + 1} control points, got {n_ctrl}")
    if breakpoints is None:
        interior = np.linspace(0.0, 1.0, n_int + 2)[1:-1]
    else:
        interior = np.asarray(breakpoints, dtype=float)
        if interior.shape != (n_int,) or np.any(np.diff(interior) <= 0) or (n_int and (interior[0] <= 0 or interior[-1] >= 1)):
            raise ValueError("breakpoints must be strictly increasing interior values in (0, 1)")
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def _basis_deg(knots: np.ndarray, s: float, degree: int) -> np.ndarray:
    """All basis functions N_{i,degree}(s) (Cox-de Boor, eqs. 2-3); the last span is closed at s = 1."""
    n_basis0 = len(knots) - 1
    N = np.zeros(n_basis0)
    # eq. 3, with the half-open interval closed at the right end so that s = 1 is covered
    last = max(i for i in range(n_basis0) if knots[i] < knots[i + 1])
    for i in range(n_basis0):
        if knots[i] <= s < knots[i + 1] or (i == last and s == knots[i + 1]):
            N[i] = 1.0
    for p in range(1, degree + 1):  # eq. 2
        Np = np.zeros(n_basis0 - p)
        for i in range(n_basis0 - p):
            left = knots[i + p] - knots[i]
            right = knots[i + p + 1] - knots[i + 1]
            a = (s - knots[i]) / left * N[i] if left > 0 else 0.0
            b = (knots[i + p + 1] - s) / right * N[i + 1] if right > 0 else 0.0
            Np[i] = a + b
        N = Np
    return N


def basis_matrix(knots: np.ndarray, s, deriv: int = 0, degree: int = DEGREE) -> np.ndarray:
    """Matrix ``B`` (len(s) x n_ctrl) with ``B @ P = d^deriv q / ds^deriv`` at the parameters ``s``.

    Derivatives use the standard identity: the derivative of a degree-p B-spline is a degree-(p-1)
    B-spline on the same knots without their end knots, with control points
    ``p (P_{i+1} - P_i) / (t_{i+p+1} - t_{i+1})``.
    """
    knots = np.asarray(knots, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if np.any(s < -1e-12) or np.any(s > 1 + 1e-12):
        raise ValueError("B-spline parameter outside [0, 1]")
    s = np.clip(s, 0.0, 1.0)
    n_ctrl = len(knots) - degree - 1
    # D maps control points to the control points of the deriv-th derivative spline
    D = np.eye(n_ctrl)
    t, p = knots, degree
    for _ in range(deriv):
        n = D.shape[0]
        Dk = np.zeros((n - 1, n))
        for i in range(n - 1):
            denom = t[i + p + 1] - t[i + 1]
            if denom > 0:
                Dk[i, i] = -p / denom
                Dk[i, i + 1] = p / denom
        D = Dk @ D
        t, p = t[1:-1], p - 1
    if p < 0:
        return np.zeros((len(s), n_ctrl))
    B = np.array([_basis_deg(t, si, p) for si in s])
    return B @ D


def fit_control_points(knots: np.ndarray, s, values, degree: int = DEGREE) -> np.ndarray:
    """Least-squares control points (n_ctrl x n_series) reproducing ``values`` (len(s) x n_series) at ``s``."""
    B = basis_matrix(knots, s, 0, degree)
    P, *_ = np.linalg.lstsq(B, np.asarray(values, dtype=float), rcond=None)
    return P


def fit_constrained(knots, s, values, rows, targets, degree: int = DEGREE, accel_weight: float = 0.0) -> np.ndarray:
    """Least-squares control points subject to exact linear conditions ``rows @ P = targets`` (KKT).

    ``accel_weight`` adds ``accel_weight * integral over [0, 1] of (d2/ds2 spline)^2`` to the fit, which
    keeps the profile from wiggling where the data and the conditions disagree."""
    B = basis_matrix(knots, s, 0, degree)
    n = B.shape[1]
    rows = np.atleast_2d(rows)
    A = B.T @ B
    if accel_weight > 0:
        xg, wg = np.polynomial.legendre.leggauss(8)
        brk = np.unique(knots)
        for a, b in zip(brk[:-1], brk[1:]):
            sq = 0.5 * (b - a) * xg + 0.5 * (a + b)
            D2 = basis_matrix(knots, sq, 2, degree)
            A = A + accel_weight * 0.5 * (b - a) * (D2.T * wg) @ D2
    K = np.block([[A, rows.T], [rows, np.zeros((len(rows), len(rows)))]])
    rhs = np.vstack([B.T @ np.asarray(values, float), np.atleast_2d(targets)])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    return sol[:n]
