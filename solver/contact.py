"""Foot-ground contact geometry: a smooth convex rolling sole (heel, gently curved midfoot, ball).

Why a rolling sole.  A foot held flat through support cannot reach a running step without breaking the
ankle limit, and a flat, exact-spot landing gives torque spikes; the heel must strike first and the
foot must roll over the ball.  In the sagittal plane of the foot the sole is a convex curve described
by its radius of curvature as a function of the foot's pitch relative to the ground ``alpha`` (toes up
positive)::

    rho(alpha) = r_end + (R_mid - r_end) * exp(-(alpha / alpha_w)**4)

tight at the heel and the ball (``r_end``), nearly flat under the midfoot (``R_mid``) over about
``+-alpha_w``.  With the outward normal ``n(alpha) = (-sin a, -cos a)`` in the foot frame, the contact
point and the rolled arc length are

    c(alpha) = c(0) + int_0^alpha rho(psi) (-cos psi, sin psi) dpsi,      s(alpha) = int_0^alpha rho dpsi

and rolling without slip puts the contact on the ground at ``u_ref - s(alpha)`` along the foot's
heading.  The material point at the contact then has zero velocity (the paper's eq. 24 holds at every
instant of support, not only at strike).  The integrals use 24-point Gauss-Legendre quadrature, a smooth
function of ``alpha`` with exact derivatives under algorithmic differentiation.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)

ALPHA_W = 0.25       # rad, half-width of the flat midfoot region
R_END = 0.02         # m, heel and ball radius of curvature
ALPHA_REF = 0.6      # rad: pitch at which the contact reaches the heel (+) or the ball (-)
HEEL_MARGIN = 0.015  # m: heel contact this far in front of the posterior end of the foot


class Sole:
    """Rolling-sole geometry of one foot (foot frame: origin at the ankle joint, x forward, y up)."""

    def __init__(self, ankle_height: float, heel_x: float, ball_x: float):
        self.ankle_height = ankle_height
        # choose R_mid so that alpha = +-ALPHA_REF puts the contact under the heel and the ball
        psi = 0.5 * ALPHA_REF * (_GL_X + 1)
        w = 0.5 * ALPHA_REF * _GL_W
        i1 = np.sum(w * np.cos(psi))
        i2 = np.sum(w * np.exp(-(psi / ALPHA_W) ** 4) * np.cos(psi))
        half_span = 0.5 * (ball_x - heel_x - HEEL_MARGIN)
        self.r_mid = (half_span - R_END * i1) / i2 + R_END
        # a tuple, not an array: the numbers may be CasADi symbols (solver.params)
        self.c0 = (0.5 * (heel_x + HEEL_MARGIN + ball_x), -ankle_height)

    def rho(self, psi):
        return R_END + (self.r_mid - R_END) * np.exp(-(psi / ALPHA_W) ** 4) if isinstance(psi, (float, np.ndarray)) \
            else R_END + (self.r_mid - R_END) * ca.exp(-(psi / ALPHA_W) ** 4)

    def contact(self, alpha):
        """(c_x, c_y, s): contact point in the foot frame and rolled arc length at pitch ``alpha``."""
        cx, cy, s = self.c0[0], self.c0[1], 0
        for xk, wk in zip(_GL_X, _GL_W):
            psi = 0.5 * alpha * (xk + 1)
            r = self.rho(psi) * 0.5 * alpha * wk
            cx = cx - r * ca.cos(psi)
            cy = cy + r * ca.sin(psi)
            s = s + r
        return cx, cy, s

    def contact_at(self, alpha: float):
        """``contact`` at a numeric pitch: floats for a numeric sole, SX expressions for a symbolic one."""
        if isinstance(self.r_mid, (ca.SX, ca.MX)):
            return tuple(self.contact(alpha))
        return tuple(float(v) for v in self.contact_numeric(alpha))

    def contact_numeric(self, alpha: float):
        f = ca.Function("c", [a := ca.SX.sym("a")], [ca.vertcat(*self.contact(a))])
        return np.array(f(alpha)).ravel()
