"""Kinematics and inverse dynamics of a :class:`~solver.model.Skeleton`, written once in CasADi symbols.

All functions are pure: ``f(skeleton, q, qd, qdd, ...)`` with CasADi ``SX``/``MX`` (or numeric) column
vectors.  Wrap them in a ``casadi.Function`` to evaluate numerically.

* :func:`forward_kinematics_abc` is the paper's recursive kinematics (eq. 10): ``A_i = A_{i-1} T_i``,
  ``B_i = dA_i/dt``, ``C_i = d2A_i/dt2`` with 4x4 transforms, so that a body point ``x`` (homogeneous,
  link frame) has world position ``A x``, velocity ``B x`` and acceleration ``C x``.
* :func:`inverse_dynamics` is the recursive Newton-Euler algorithm (O(n), equivalent to the recursive
  Lagrangian of eq. 13; Featherstone 2008, "Rigid Body Dynamics Algorithms", ch. 5), evaluated in world
  coordinates.  It returns the generalized force of *every* DOF, the six global ones included, and the
  net external wrench the motion needs (force and moment about the world origin).  External wrenches
  on any link (world frame, moment about the world origin) are inputs.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .model import GRAVITY, Skeleton


def _c(x):
    """A constant of the skeleton as a CasADi matrix: numeric (DM), or symbolic (SX) when the skeleton's
    numbers are parameters (:func:`solver.params.parametric_skeleton`)."""
    return x if isinstance(x, (ca.SX, ca.MX)) else ca.DM(x)


def _has_mass(L) -> bool:
    return isinstance(L.mass, (ca.SX, ca.MX)) or L.mass > 0


def _rz(q):
    c, s = ca.cos(q), ca.sin(q)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def _motion4(kind, q, order=0):
    """4x4 motion of a row and its derivatives w.r.t. q (order 0, 1, 2)."""
    if kind == "prismatic":
        if order == 0:
            return ca.vertcat(ca.horzcat(ca.DM.eye(3), ca.vertcat(0, 0, q)), ca.DM([[0, 0, 0, 1]]))
        M = ca.DM.zeros(4, 4)
        if order == 1:
            M[2, 3] = 1
        return M
    c, s = ca.cos(q), ca.sin(q)
    if order == 0:
        R = ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))
    elif order == 1:
        R = ca.vertcat(ca.horzcat(-s, -c), ca.horzcat(c, -s))
    else:
        R = ca.vertcat(ca.horzcat(-c, s), ca.horzcat(-s, -c))
    M = ca.SX.zeros(4, 4) if isinstance(q, ca.SX) else ca.MX.zeros(4, 4) if isinstance(q, ca.MX) else ca.DM.zeros(4, 4)
    M[0:2, 0:2] = R
    if order == 0:
        M[2, 2] = 1
        M[3, 3] = 1
    return M


def forward_kinematics_abc(skel: Skeleton, q, qd=None, qdd=None):
    """Paper eq. 10: lists A, B, C of 4x4 world transforms of every link and their time derivatives."""
    n = skel.nq
    qd = ca.DM.zeros(n) if qd is None else qd
    qdd = ca.DM.zeros(n) if qdd is None else qdd
    A, B, C = [], [], []
    for i, L in enumerate(skel.links):
        O = _c(L.X_origin)
        T = ca.mtimes(O, _motion4(L.kind, q[i], 0))
        dT = ca.mtimes(O, _motion4(L.kind, q[i], 1))
        d2T = ca.mtimes(O, _motion4(L.kind, q[i], 2))
        if L.parent < 0:
            Ap, Bp, Cp = ca.DM.eye(4), ca.DM.zeros(4, 4), ca.DM.zeros(4, 4)
        else:
            Ap, Bp, Cp = A[L.parent], B[L.parent], C[L.parent]
        A.append(ca.mtimes(Ap, T))                                                       # (10a)
        B.append(ca.mtimes(Bp, T) + ca.mtimes(Ap, dT) * qd[i])                           # (10b)
        C.append(ca.mtimes(Cp, T) + 2 * ca.mtimes(Bp, dT) * qd[i]                        # (10c)
                 + ca.mtimes(Ap, d2T) * qd[i] ** 2 + ca.mtimes(Ap, dT) * qdd[i])
    return A, B, C


def link_poses(skel: Skeleton, q):
    """World rotation and origin of every link (eq. 8), cheaper than eq. 10 when rates are not needed."""
    Rs, ps = [], []
    for i, L in enumerate(skel.links):
        R0, p0 = _c(L.X_origin[:3, :3]), _c(L.X_origin[:3, 3])
        Rp, pp = (ca.DM.eye(3), ca.DM.zeros(3)) if L.parent < 0 else (Rs[L.parent], ps[L.parent])
        Rj = ca.mtimes(Rp, R0)
        if L.kind == "revolute":
            Rs.append(ca.mtimes(Rj, _rz(q[i])))
            ps.append(pp + ca.mtimes(Rp, p0))
        else:
            Rs.append(Rj)
            ps.append(pp + ca.mtimes(Rp, p0) + Rj[:, 2] * q[i])
    return Rs, ps


def point_position(skel: Skeleton, q, link: int, point):
    Rs, ps = link_poses(skel, q)
    return ps[link] + ca.mtimes(Rs[link], _c(point))


def center_of_mass(skel: Skeleton, q):
    Rs, ps = link_poses(skel, q)
    m = skel.total_mass
    c = 0
    for i, L in enumerate(skel.links):
        if _has_mass(L):
            c = c + L.mass * (ps[i] + ca.mtimes(Rs[i], _c(L.com)))
    return c / m


def chain_transform(skel: Skeleton, q, base: int, tip: int):
    """4x4 pose of link ``tip`` in the frame of link ``base`` (``base`` an ancestor of ``tip``)."""
    chain = []
    i = tip
    while i != base:
        if i < 0:
            raise ValueError("base is not an ancestor of tip")
        chain.append(i)
        i = skel.links[i].parent
    T = ca.DM.eye(4)
    for i in reversed(chain):
        L = skel.links[i]
        T = ca.mtimes(T, ca.mtimes(_c(L.X_origin), _motion4(L.kind, q[i], 0)))
    return T


def inverse_dynamics(skel: Skeleton, q, qd, qdd, external=None, gravity=GRAVITY, contact_link=None):
    """Recursive Newton-Euler inverse dynamics, O(n).

    ``external``: optional dict ``link index -> (F, M_O)``, an external force on that link and its
    moment about the world origin, both in world coordinates.

    Returns ``(tau, F_root, M_root_O)``: generalized forces of all ``nq`` DOF (N for prismatic, N·m for
    revolute), and the wrench the world must supply at the root for this motion (force, moment about
    the world origin).  With a floating base, ``tau[:6] == 0`` exactly when the external wrenches equal
    that root wrench.

    ``contact_link``: if given, the root wrench is supplied by the ground *through that link* (single
    support): the returned ``tau`` is the inverse dynamics with that external wrench applied to the link
    (``tau[:6]`` vanishes identically; joint torques on the path from the root to the link change by
    ``-J^T w``), and ``(F_root, M_root_O)`` is then the ground reaction wrench.
    """
    n = skel.nq
    g = ca.DM(gravity)
    R, p, w, al, a, z = [], [], [], [], [], []
    F, N = [], []
    for i, L in enumerate(skel.links):
        R0, p0 = _c(L.X_origin[:3, :3]), _c(L.X_origin[:3, 3])
        if L.parent < 0:
            Rp, pp, wp, alp, ap = ca.DM.eye(3), ca.DM.zeros(3), ca.DM.zeros(3), ca.DM.zeros(3), ca.DM.zeros(3)
        else:
            k = L.parent
            Rp, pp, wp, alp, ap = R[k], p[k], w[k], al[k], a[k]
        Rj = ca.mtimes(Rp, R0)
        zw = Rj[:, 2]
        d = ca.mtimes(Rp, p0)
        if L.kind == "revolute":
            Ri, pi = ca.mtimes(Rj, _rz(q[i])), pp + d
            wi = wp + zw * qd[i]
            ali = alp + zw * qdd[i] + ca.cross(wp, zw) * qd[i]
            ai = ap + ca.cross(alp, d) + ca.cross(wp, ca.cross(wp, d))
        else:
            d = d + zw * q[i]
            Ri, pi = Rj, pp + d
            wi, ali = wp, alp
            ai = (ap + ca.cross(alp, d) + ca.cross(wp, ca.cross(wp, d))
                  + 2 * ca.cross(wp, zw) * qd[i] + zw * qdd[i])
        R.append(Ri); p.append(pi); w.append(wi); al.append(ali); a.append(ai); z.append(zw)
        if _has_mass(L):
            r = ca.mtimes(Ri, _c(L.com))
            ac = ai + ca.cross(ali, r) + ca.cross(wi, ca.cross(wi, r))
            Iw = ca.mtimes([Ri, _c(L.inertia), Ri.T])
            Fi = L.mass * (ac - g)
            Ni = ca.mtimes(Iw, ali) + ca.cross(wi, ca.mtimes(Iw, wi)) + ca.cross(r, Fi)
        else:
            Fi, Ni = ca.DM.zeros(3), ca.DM.zeros(3)
        if external and i in external:
            Fe, Me = external[i]
            Fi = Fi - Fe
            Ni = Ni - (Me - ca.cross(pi, Fe))
        F.append(Fi); N.append(Ni)
    tau = [None] * n
    for i in reversed(range(n)):
        L = skel.links[i]
        tau[i] = ca.dot(z[i], N[i]) if L.kind == "revolute" else ca.dot(z[i], F[i])
        k = L.parent
        if k >= 0:
            F[k] = F[k] + F[i]
            N[k] = N[k] + N[i] + ca.cross(p[i] - p[k], F[i])
    roots = [i for i, L in enumerate(skel.links) if L.parent < 0]
    F_root = sum((F[i] for i in roots), ca.DM.zeros(3))
    M_root = sum((N[i] + ca.cross(p[i], F[i]) for i in roots), ca.DM.zeros(3))
    if contact_link is not None:
        i = contact_link
        while i >= 0:  # ancestors of the contact link: subtract z_j . (moment of the wrench about p_j)
            if skel.links[i].kind == "revolute":
                tau[i] = tau[i] - ca.dot(z[i], M_root - ca.cross(p[i], F_root))
            else:
                tau[i] = tau[i] - ca.dot(z[i], F_root)
            i = skel.links[i].parent
    return ca.vertcat(*tau), F_root, M_root


def time_derivatives(expr, x, xd, xdd):
    """d/dt and d2/dt2 of ``expr(x(t))`` given x, xd, xdd (chain rule by algorithmic differentiation)."""
    J = ca.jacobian(expr, x)
    ed = ca.mtimes(J, xd)
    edd = ca.mtimes(J, xdd) + ca.mtimes(ca.jacobian(ed, x), xd)
    return ed, edd
