"""Tests for solver.dynamics: recursive kinematics (eq. 10) and Newton-Euler inverse dynamics.

Independent references: the paper's single-pendulum equation (eq. 15) integrated with scipy, Pinocchio's
RNEA / kinematics / centroidal dynamics on the exported URDF, Newton's laws for the whole body, and
finite differences.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from conftest import (S_MIRROR, evaluate_id, id_function, pin_generalized_forces, pin_model, random_state,
                      skeleton)
from solver.dynamics import (center_of_mass, forward_kinematics_abc, inverse_dynamics, link_poses,
                             time_derivatives)
from solver.model import GRAVITY, Link, Skeleton, Subject, homog, rot

G = 9.81
MODELS = ["lower26", "full55"]


def rel_err(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


# ------------------------------------------------------------------------------------------------
# (a) the paper's single pendulum, eq. 15:  I_pivot q'' + m g (l/2) cos(q) = tau

M_BAR, L_BAR = 0.5, 0.4
I_PIVOT = M_BAR * L_BAR ** 2 / 3


def pendulum(com_dir="x", theta0=0.0, pivot=(0.0, 0.0, 0.0)):
    """A one-link skeleton: slender bar of mass 0.5 kg and length 0.4 m on a revolute joint about z.

    ``com_dir="x"``: the bar lies along the link's +x axis (horizontal at q = 0 as in the paper);
    ``"-y"``: along -y (hanging at q = 0).  ``theta0`` rotates the row frame about z, ``pivot``
    translates it; neither changes the physics except the angle offset.
    """
    Icom = M_BAR * L_BAR ** 2 / 12
    if com_dir == "x":
        com, inertia = np.array([L_BAR / 2, 0, 0]), np.diag([0.0, Icom, Icom])
    else:
        com, inertia = np.array([0, -L_BAR / 2, 0]), np.diag([Icom, 0.0, Icom])
    link = Link(name="swing", kind="revolute", parent=-1, X_origin=homog(rot([0, 0, 1], theta0), pivot),
                lower=-np.inf, upper=np.inf, mass=M_BAR, com=com, inertia=inertia)
    return Skeleton(name="pendulum", subject=Subject(), links=(link,), segments=(), feet={},
                    mirror_index=np.array([0]), mirror_sign=np.array([1.0]), anchors={})


def gravity_torque(q, com_dir, theta0):
    """m g (l/2) times the lever arm of the bar's weight about the pivot (eq. 15's cos q term)."""
    phi = q + theta0
    return M_BAR * G * L_BAR / 2 * (math.cos(phi) if com_dir == "x" else math.sin(phi))


def pendulum_id(sk):
    q, qd, qdd = ca.SX.sym("q"), ca.SX.sym("qd"), ca.SX.sym("qdd")
    tau, F, M = inverse_dynamics(sk, q, qd, qdd)
    return ca.Function("pid", [q, qd, qdd], [tau, F, M])


PENDULA = [("x", 0.0, (0, 0, 0)), ("x", 0.7, (0.3, 1.2, -0.4)), ("-y", 0.0, (0, 0, 0)),
           ("-y", -0.4, (-1.0, 0.5, 2.0))]


@pytest.mark.parametrize("com_dir, theta0, pivot", PENDULA)
def test_pendulum_free_swing_needs_no_torque(com_dir, theta0, pivot):
    """Integrate eq. 15 with tau = 0 from the horizontal bar at rest; along the trajectory (with q''
    differentiated from the integrated q', not taken from the ODE) our inverse dynamics gives ~0."""
    sk = pendulum(com_dir, theta0, pivot)
    f = pendulum_id(sk)
    q0 = -theta0 if com_dir == "x" else math.pi / 2 - theta0      # bar horizontal, at rest

    def rhs(t, y):
        return [y[1], -gravity_torque(y[0], com_dir, theta0) / I_PIVOT]

    T = 1.5
    sol = solve_ivp(rhs, (0, T), [q0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
    assert sol.success
    ts = np.linspace(0.05, T - 0.05, 60)
    h = 1e-4
    qs = sol.sol(ts)
    qdd_fd = (sol.sol(ts + h)[1] - sol.sol(ts - h)[1]) / (2 * h)
    # sanity: the bar really swings through a large arc (passes the vertical)
    assert np.ptp(qs[0]) > 2.5
    taus = np.array([float(f(q, qd, a)[0]) for q, qd, a in zip(qs[0], qs[1], qdd_fd)])
    assert np.max(np.abs(taus)) < 1e-6
    # the root force is Newton's second law for the bar's centre of mass
    for q, qd, a in zip(qs[0][::7], qs[1][::7], qdd_fd[::7]):
        _, F, _ = f(q, qd, a)
        phi = q + theta0
        # COM position relative to the pivot, r = l/2 (cos phi, sin phi) or l/2 (sin phi, -cos phi)
        if com_dir == "x":
            acc = L_BAR / 2 * np.array([-math.sin(phi) * a - math.cos(phi) * qd ** 2,
                                        math.cos(phi) * a - math.sin(phi) * qd ** 2, 0])
        else:
            acc = L_BAR / 2 * np.array([math.cos(phi) * a - math.sin(phi) * qd ** 2,
                                        math.sin(phi) * a + math.cos(phi) * qd ** 2, 0])
        np.testing.assert_allclose(np.array(F).ravel(), M_BAR * (acc - GRAVITY), atol=1e-6)


@pytest.mark.parametrize("com_dir, theta0, pivot", PENDULA)
def test_pendulum_prescribed_motion_matches_eq15(com_dir, theta0, pivot):
    sk = pendulum(com_dir, theta0, pivot)
    f = pendulum_id(sk)
    for t in np.linspace(0, 3, 31):
        q = 0.8 * math.sin(2.1 * t) + 0.3 * t - 0.2
        qd = 0.8 * 2.1 * math.cos(2.1 * t) + 0.3
        qdd = -0.8 * 2.1 ** 2 * math.sin(2.1 * t)
        expected = I_PIVOT * qdd + gravity_torque(q, com_dir, theta0)
        assert float(f(q, qd, qdd)[0]) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_pendulum_static_holding_torque_is_the_gravity_moment():
    f = pendulum_id(pendulum())
    assert float(f(0.0, 0, 0)[0]) == pytest.approx(M_BAR * G * L_BAR / 2, rel=1e-14)
    assert float(f(math.pi / 2, 0, 0)[0]) == pytest.approx(0.0, abs=1e-14)
    assert float(f(0.0, 0, 1.0)[0]) - float(f(0.0, 0, 0)[0]) == pytest.approx(I_PIVOT, rel=1e-14)


# ------------------------------------------------------------------------------------------------
# (b) agreement with Pinocchio's RNEA on the exported URDF

def pin_rnea(sk, m, perm, q, qd, qdd, ext=None):
    if ext is not None:
        link, F, M_O = ext
        ext = (sk.dof_names[link], F, M_O)
    return pin_generalized_forces(m, perm, sk.dof_names, q, qd, qdd, ext)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("sex", ["female", "male"])
@pytest.mark.parametrize("backpack", [0.0, 20.0])
@pytest.mark.parametrize("with_external", [False, True])
def test_inverse_dynamics_matches_pinocchio(model, sex, backpack, with_external, rng):
    sk = skeleton(model, sex, backpack)
    m, perm = pin_model(sk)
    f = id_function(model, sex, backpack, "right" if with_external else None)
    foot = sk.feet["right"].link
    for _ in range(5):
        q, qd, qdd = random_state(rng, sk.nq)
        F, M = 800 * rng.standard_normal(3), 100 * rng.standard_normal(3)
        ours, _, _ = evaluate_id(f, q, qd, qdd, F, M)
        ref = pin_rnea(sk, m, perm, q, qd, qdd, (foot, F, M) if with_external else None)
        assert rel_err(ours, ref) < 1e-8


# ------------------------------------------------------------------------------------------------
# (c) floating-base identities

@pytest.mark.parametrize("model", MODELS)
def test_root_wrench_applied_at_the_foot_cancels_global_generalized_forces(model, rng):
    sk = skeleton(model)
    f = id_function(model, ext="right")
    for _ in range(4):
        q, qd, qdd = random_state(rng, sk.nq)
        tau0, Fr, Mr = evaluate_id(f, q, qd, qdd)
        scale = np.max(np.abs(tau0[:6]))
        assert scale > 1.0
        tau1, Fr1, Mr1 = evaluate_id(f, q, qd, qdd, Fr, Mr)
        assert np.max(np.abs(tau1[:6])) < 1e-10 * scale
        assert np.max(np.abs(Fr1)) < 1e-10 * np.max(np.abs(Fr))
        assert np.max(np.abs(Mr1)) < 1e-10 * np.max(np.abs(Mr))


@pytest.mark.parametrize("model", MODELS)
def test_global_generalized_forces_are_projections_of_the_root_wrench(model, rng):
    """tau of the three (world-aligned) translations is F_root; tau of the three pelvis rotations is
    the root moment about the pelvis origin projected on each rotation axis."""
    sk = skeleton(model)
    f = id_function(model, ext=None)
    q, qd, qdd = random_state(rng, sk.nq)
    tau, Fr, Mr = evaluate_id(f, q, qd, qdd)
    np.testing.assert_allclose(tau[:3], Fr, rtol=1e-12, atol=1e-9)
    qs = ca.SX.sym("q", sk.nq)
    Rs, ps = link_poses(sk, qs)
    # axis of row i in the world = z of (parent pose * X_origin); pelvis origin = origin of link 2
    axes = [ca.mtimes(Rs[sk.links[i].parent], ca.DM(sk.links[i].X_origin[:3, :3]))[:, 2] for i in (3, 4, 5)]
    fa = ca.Function("ax", [qs], axes + [ps[5]])
    out = [np.array(v).ravel() for v in fa(q)]
    p_pelvis = out[3]
    M_pelvis = Mr - np.cross(p_pelvis, Fr)
    np.testing.assert_allclose(tau[3:6], [z @ M_pelvis for z in out[:3]], rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("backpack", [0.0, 20.0])
def test_static_root_wrench_is_the_weight(model, backpack, rng):
    sk = skeleton(model, "male", backpack)
    f = id_function(model, "male", backpack, None)
    qs = ca.SX.sym("q", sk.nq)
    fc = ca.Function("com", [qs], [center_of_mass(sk, qs)])
    z = np.zeros(sk.nq)
    for _ in range(3):
        q = 0.4 * rng.standard_normal(sk.nq)
        _, Fr, Mr = evaluate_id(f, q, z, z)
        W = sk.total_mass * G
        np.testing.assert_allclose(Fr, [0, W, 0], rtol=1e-12, atol=1e-10)
        c = np.array(fc(q)).ravel()
        np.testing.assert_allclose(Mr, np.cross(c, Fr), rtol=1e-11, atol=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_root_wrench_obeys_newton_euler_for_the_whole_body(model, rng):
    """F_root = m (a_com - g) (with a_com from time_derivatives of center_of_mass) and
    M_root = dH_G/dt + c x F_root (rate of centroidal angular momentum from Pinocchio)."""
    sk = skeleton(model)
    f = id_function(model, ext=None)
    m, perm = pin_model(sk)
    d = m.createData()
    qs, qds, qdds = ca.SX.sym("q", sk.nq), ca.SX.sym("qd", sk.nq), ca.SX.sym("qdd", sk.nq)
    c = center_of_mass(sk, qs)
    _, cdd = time_derivatives(c, qs, qds, qdds)
    fc = ca.Function("c", [qs, qds, qdds], [c, cdd])
    for _ in range(3):
        q, qd, qdd = random_state(rng, sk.nq)
        _, Fr, Mr = evaluate_id(f, q, qd, qdd)
        cv, acc = (np.array(v).ravel() for v in fc(q, qd, qdd))
        np.testing.assert_allclose(Fr, sk.total_mass * (acc - GRAVITY), rtol=1e-10, atol=1e-8)
        dhg = pin.computeCentroidalMomentumTimeVariation(m, d, q[perm], qd[perm], qdd[perm])
        np.testing.assert_allclose(d.com[0], cv, atol=1e-12)
        assert rel_err(Mr, dhg.angular + np.cross(cv, Fr)) < 1e-9


# ------------------------------------------------------------------------------------------------
# (d) algorithmic derivatives vs central finite differences

@pytest.mark.parametrize("model", MODELS)
def test_jacobians_match_finite_differences(model, rng):
    sk = skeleton(model)
    n = sk.nq
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    F, M = ca.SX.sym("F", 3), ca.SX.sym("M", 3)
    tau, _, _ = inverse_dynamics(sk, q, qd, qdd, external={sk.feet["left"].link: (F, M)})
    ftau = ca.Function("tau", [q, qd, qdd, F, M], [tau])
    fjac = ca.Function("jtau", [q, qd, qdd, F, M],
                       [ca.jacobian(tau, q), ca.jacobian(tau, qd), ca.jacobian(tau, qdd)])
    x = list(random_state(rng, n)) + [300 * rng.standard_normal(3), 50 * rng.standard_normal(3)]
    J = [np.array(j) for j in fjac(*x)]
    h = 1e-6
    for k in range(3):
        Jfd = np.zeros((n, n))
        for j in range(n):
            xp = [v.copy() for v in x]; xm = [v.copy() for v in x]
            xp[k][j] += h; xm[k][j] -= h
            Jfd[:, j] = (np.array(ftau(*xp)).ravel() - np.array(ftau(*xm)).ravel()) / (2 * h)
        assert rel_err(J[k], Jfd) < 1e-5, k


def mass_matrix(model, q):
    sk = skeleton(model)
    f = id_function(model, ext=None)
    z = np.zeros(sk.nq)
    t0 = evaluate_id(f, q, z, z)[0]
    return np.column_stack([evaluate_id(f, q, z, e)[0] - t0 for e in np.eye(sk.nq)])


NECK = tuple(f"{lvl}_{m}" for lvl in ("neck_lower", "neck_mid", "neck_upper")
             for m in ("extension", "bending", "rotation")) + ("head_extension", "head_bending")


@pytest.mark.parametrize("model", MODELS)
def test_mass_matrix_symmetric_psd_and_definite_outside_the_neck(model, rng):
    """d tau / d qdd is the joint-space mass matrix: symmetric, positive semi-definite, and positive
    definite on every DOF except the cervical chain (see the next test)."""
    sk = skeleton(model)
    Mq = mass_matrix(model, 0.4 * rng.standard_normal(sk.nq))
    np.testing.assert_allclose(Mq, Mq.T, atol=1e-12 * np.max(np.abs(Mq)))
    w = np.linalg.eigvalsh(Mq)
    assert w[0] > -1e-12 * w[-1]
    keep = [i for i, nm in enumerate(sk.dof_names) if nm not in NECK]
    assert np.min(np.linalg.eigvalsh(Mq[np.ix_(keep, keep)])) > 1e-6


@pytest.mark.parametrize("model", ["lower26", "full55"])  # full55: every cervical link carries mass
def test_mass_matrix_positive_definite(model, rng):
    sk = skeleton(model)
    Mq = mass_matrix(model, 0.4 * rng.standard_normal(sk.nq))
    w = np.linalg.eigvalsh(0.5 * (Mq + Mq.T))
    assert w[0] > 1e-8 * w[-1]


# ------------------------------------------------------------------------------------------------
# (e) eq.-10 kinematics

def abc_function(sk):
    q, qd, qdd = (ca.SX.sym(s, sk.nq) for s in ("q", "qd", "qdd"))
    A, B, C = forward_kinematics_abc(sk, q, qd, qdd)
    Rs, ps = link_poses(sk, q)
    n = sk.nq
    f = ca.Function("abc", [q, qd, qdd], A + B + C + Rs + ps)

    def ev(qv, qdv, qddv):
        out = [np.array(v) for v in f(qv, qdv, qddv)]
        return out[:n], out[n:2 * n], out[2 * n:3 * n], out[3 * n:4 * n], [p.ravel() for p in out[4 * n:]]
    return ev


@pytest.mark.parametrize("model", MODELS)
def test_abc_matches_link_poses_and_finite_differences(model, rng):
    sk = skeleton(model)
    ev = abc_function(sk)
    q0, qd0, qdd0 = random_state(rng, sk.nq)
    A, B, C, Rs, ps = ev(q0, qd0, qdd0)
    for i in range(sk.nq):
        np.testing.assert_allclose(A[i][:3, :3], Rs[i], atol=1e-13)
        np.testing.assert_allclose(A[i][:3, 3], ps[i], atol=1e-13)
        np.testing.assert_allclose(A[i][3], [0, 0, 0, 1], atol=0)
        np.testing.assert_allclose(B[i][3], 0, atol=0)
        np.testing.assert_allclose(C[i][3], 0, atol=0)

    def along(t):  # q(t) = q0 + qd0 t + qdd0 t^2 / 2
        return ev(q0 + qd0 * t + 0.5 * qdd0 * t ** 2, qd0 + qdd0 * t, qdd0)

    h = 1e-5
    Ap, Bp, _, _, _ = along(h)
    Am, Bm, _, _, _ = along(-h)
    x = np.append(rng.standard_normal(3), 1.0)     # a body point (homogeneous, link frame)
    for i in range(sk.nq):
        dA = (Ap[i] - Am[i]) / (2 * h)
        dB = (Bp[i] - Bm[i]) / (2 * h)
        assert rel_err(B[i] @ x, dA @ x) < 1e-7
        assert rel_err(C[i] @ x, dB @ x) < 1e-7
        assert np.max(np.abs(B[i] - dA)) < 1e-7 * max(1.0, np.max(np.abs(B[i])))
        assert np.max(np.abs(C[i] - dB)) < 1e-7 * max(1.0, np.max(np.abs(C[i])))


@pytest.mark.parametrize("model", MODELS)
def test_kinematics_match_pinocchio(model, rng):
    sk = skeleton(model)
    m, perm = pin_model(sk)
    d = m.createData()
    ev = abc_function(sk)
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for _ in range(3):
        q, qd, qdd = random_state(rng, sk.nq)
        A, B, C, _, _ = ev(q, qd, qdd)
        pin.forwardKinematics(m, d, q[perm], qd[perm], qdd[perm])
        for i, name in enumerate(sk.dof_names):
            jid = m.getJointId(name)
            np.testing.assert_allclose(A[i][:3, 3], d.oMi[jid].translation, atol=1e-12)
            np.testing.assert_allclose(A[i][:3, :3], d.oMi[jid].rotation, atol=1e-12)
            v = pin.getVelocity(m, d, jid, frame)
            np.testing.assert_allclose(B[i][:3, 3], v.linear, atol=1e-10)
            W = B[i][:3, :3] @ A[i][:3, :3].T         # = skew(omega)
            np.testing.assert_allclose(W, -W.T, atol=1e-10)
            np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], v.angular, atol=1e-10)
            a = pin.getClassicalAcceleration(m, d, jid, frame)
            np.testing.assert_allclose(C[i][:3, 3], a.linear, atol=1e-9)


# ------------------------------------------------------------------------------------------------
# (f) time_derivatives

def test_time_derivatives_of_a_simple_expression():
    x, xd, xdd = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("xdd", 2)
    e = ca.vertcat(ca.sin(x[0]) * x[1] ** 2, x[0] * x[1])
    ed, edd = time_derivatives(e, x, xd, xdd)
    f = ca.Function("f", [x, xd, xdd], [ed, edd])
    rng = np.random.default_rng(3)
    for _ in range(5):
        (a, b), (ad, bd), (add, bdd) = rng.standard_normal((3, 2))
        got_d, got_dd = (np.array(v).ravel() for v in f([a, b], [ad, bd], [add, bdd]))
        # e1 = sin(a) b^2
        e1d = math.cos(a) * ad * b ** 2 + 2 * math.sin(a) * b * bd
        e1dd = (-math.sin(a) * ad ** 2 * b ** 2 + math.cos(a) * add * b ** 2 + 4 * math.cos(a) * ad * b * bd
                + 2 * math.sin(a) * bd ** 2 + 2 * math.sin(a) * b * bdd)
        # e2 = a b
        e2d = ad * b + a * bd
        e2dd = add * b + 2 * ad * bd + a * bdd
        np.testing.assert_allclose(got_d, [e1d, e2d], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(got_dd, [e1dd, e2dd], rtol=1e-13, atol=1e-13)


def test_time_derivatives_along_a_trajectory_match_finite_differences():
    sk = skeleton("lower26")
    q, qd, qdd = (ca.SX.sym(s, sk.nq) for s in ("q", "qd", "qdd"))
    c = center_of_mass(sk, q)
    cd, cdd = time_derivatives(c, q, qd, qdd)
    f = ca.Function("c", [q, qd, qdd], [c, cd, cdd])
    rng = np.random.default_rng(11)
    q0, qd0, qdd0 = random_state(rng, sk.nq)
    h = 1e-4
    cp, cm = (np.array(f(q0 + qd0 * t + 0.5 * qdd0 * t * t, 0 * q0, 0 * q0)[0]).ravel() for t in (h, -h))
    c0, v0, a0 = (np.array(v).ravel() for v in f(q0, qd0, qdd0))
    np.testing.assert_allclose(v0, (cp - cm) / (2 * h), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(a0, (cp - 2 * c0 + cm) / h ** 2, rtol=1e-4, atol=1e-5)


# ------------------------------------------------------------------------------------------------
# mirror symmetry of the dynamics

@pytest.mark.parametrize("model", MODELS)
def test_inverse_dynamics_is_mirror_symmetric(model, rng):
    """tau(mirror(q, qd, qdd)) == mirror(tau); the root force reflects as a vector (S F) and the root
    moment as a pseudo-vector (-S M)."""
    sk = skeleton(model)
    f = id_function(model, ext=None)
    for _ in range(3):
        q, qd, qdd = random_state(rng, sk.nq)
        tau, Fr, Mr = evaluate_id(f, q, qd, qdd)
        taum, Frm, Mrm = evaluate_id(f, sk.mirror(q), sk.mirror(qd), sk.mirror(qdd))
        assert rel_err(taum, sk.mirror(tau)) < 1e-10
        np.testing.assert_allclose(Frm, S_MIRROR @ Fr, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(Mrm, -S_MIRROR @ Mr, rtol=1e-10, atol=1e-8)
