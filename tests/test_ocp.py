"""Physics tests of the optimal-control transcription (solver.ocp): the support and flight node
functions against Pinocchio's RNEA / kinematics / centre of mass on the exported URDF, finite
differences along trajectories, the mirror symmetry, the lifted NLP at the initial guess and the grid.

No NLP is solved here: only the node functions and the (cheap) symbolic NLP are evaluated.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from conftest import S_MIRROR, pin_generalized_forces, pin_model
from solver.model import GRAVITY
from solver.ocp import Transcription, make_grid, support_nodes
from solver.problem import RunningProblem, SolverOptions

PRM = np.array([0.1, 0.09, 0.05])          # u_ref, z0, psi0
N_STATES = 5
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def tr():
    return Transcription(RunningProblem.preset("paper-normal"))


@pytest.fixture(scope="module")
def pinm(tr):
    m, perm = pin_model(tr.sk)
    return m, perm, m.createData()


def _out(f, args):
    return {k: np.array(v, float).squeeze() for k, v in zip(f.name_out(), f(*args))}


def support_inputs(tr, rng):
    lo, hi = tr.sk.lower()[6:], tr.sk.upper()[6:]
    qj = np.clip(0.2 * rng.standard_normal(tr.nj), lo, hi)
    a3 = np.array([rng.uniform(-0.5, 0.4), rng.standard_normal(), 10 * rng.standard_normal()])
    return qj, rng.standard_normal(tr.nj), 10 * rng.standard_normal(tr.nj), a3


def flight_inputs(tr, rng):
    lo, hi = tr.sk.lower(), tr.sk.upper()
    th = np.clip(0.2 * rng.standard_normal(3), lo[3:6], hi[3:6])
    qj = np.clip(0.2 * rng.standard_normal(tr.nj), lo[6:], hi[6:])
    c_to = np.array([0.3, 1.0, 0.05]) + 0.05 * rng.standard_normal(3)
    v_to = np.array([2.0, 0.6, 0.0]) + 0.2 * rng.standard_normal(3)
    return (th, rng.standard_normal(3), 10 * rng.standard_normal(3), qj, rng.standard_normal(tr.nj),
            10 * rng.standard_normal(tr.nj), c_to, v_to, rng.uniform(0.0, 0.1))


def states(make, tr, seed):
    rng = np.random.default_rng(seed)
    return [make(tr, rng) for _ in range(N_STATES)]


def rnea(tr, pinm, q, qd, qdd, ext=None):
    """Pinocchio RNEA in our DOF order; ext = (link, F, M_O) world force and moment about O."""
    m, perm, _ = pinm
    if ext is not None:
        link, F, M_O = ext
        ext = (tr.sk.dof_names[link], F, M_O)
    return pin_generalized_forces(m, perm, tr.sk.dof_names, q, qd, qdd, ext)


def link_frame(tr, pinm, q, qd, link):
    """World placement (SE3) and LOCAL_WORLD_ALIGNED spatial velocity of a link."""
    m, perm, d = pinm
    pin.forwardKinematics(m, d, q[perm], qd[perm])
    jid = m.getJointId(tr.sk.dof_names[link])
    return pin.SE3(d.oMi[jid]), pin.getVelocity(m, d, jid, LWA)


def seg_point_world(oMi, foot, p_seg):
    X = foot.X_link_seg
    return oMi.act(X[:3, :3] @ p_seg + X[:3, 3])


# ------------------------------------------------------------------------------------------------
# 1. support node: the URDF's equations of motion with the GRF applied at the right calcaneus

@pytest.mark.parametrize("seed", [1, 2])
def test_support_node_satisfies_urdf_equations_of_motion(tr, pinm, seed):
    foot = tr.sk.feet["right"].link
    for qj, qdj, qddj, a3 in states(support_inputs, tr, seed):
        o = _out(tr.f_sup, (qj, qdj, qddj, a3, PRM))
        ref = rnea(tr, pinm, o["q"], o["qd"], o["qdd"], (foot, o["grf"], o["m_o"]))
        ours = np.concatenate([np.zeros(6), o["tau"]])
        scale = max(np.max(np.abs(o["tau"])), tr.weight)
        np.testing.assert_allclose(ref, ours, rtol=0, atol=1e-8 * scale)
        # the inputs are passed through unchanged
        np.testing.assert_array_equal(o["q"][6:], qj)
        np.testing.assert_array_equal(o["qd"][6:], qdj)
        np.testing.assert_array_equal(o["qdd"][6:], qddj)


# ------------------------------------------------------------------------------------------------
# 2. support kinematics

def test_support_contact_material_point_has_zero_velocity(tr, pinm):
    """Rolling without slip: the calcaneus material point at `contact` is at rest (eq. 24)."""
    link = tr.sk.feet["right"].link
    for qj, qdj, qddj, a3 in states(support_inputs, tr, 3):
        o = _out(tr.f_sup, (qj, qdj, qddj, a3, PRM))
        oMi, v = link_frame(tr, pinm, o["q"], o["qd"], link)
        r = o["contact"] - oMi.translation
        v_point = v.linear + np.cross(v.angular, r)
        scale = max(1.0, np.max(np.abs(v.linear)), np.max(np.abs(v.angular)))
        assert np.max(np.abs(v_point)) < 1e-9 * scale, v_point
        # the foot does move: it spins at the pitch rate about its (horizontal) lateral axis
        psi0 = PRM[2]
        np.testing.assert_allclose(v.angular, a3[1] * np.array([np.sin(psi0), 0.0, np.cos(psi0)]),
                                   atol=1e-10)


def test_support_clearance_heights_are_pinocchios_forward_kinematics(tr, pinm):
    """The support node's clearance heights (the left foot's heel and ball points, medial and lateral,
    and its toe tip; the stance foot's toe tip) are the points' world heights by Pinocchio's forward
    kinematics of the exported URDF."""
    pts = tr._foot_points(tr.foot_l) + tr._foot_points(tr.foot_r)[-1:]
    for qj, qdj, qddj, a3 in states(support_inputs, tr, 7):
        o = _out(tr.f_sup, (qj, qdj, qddj, a3, PRM))
        ref = [link_frame(tr, pinm, o["q"], o["qd"], link)[0].act(np.asarray(p, float).ravel())[1]
               for link, p in pts]
        np.testing.assert_allclose(np.ravel(o["heights"]), ref, rtol=0, atol=1e-12)


def test_support_rates_are_time_derivatives_of_the_pose(tr):
    """qd and qdd equal central finite differences of q (and of qd) along the polynomial path
    x(t) = x0 + xd0 t + xdd0 t^2/2 of alpha and the joints."""
    h = 1e-5
    for qj, qdj, qddj, a3 in states(support_inputs, tr, 4):
        def at(t):
            a = np.array([a3[0] + a3[1] * t + 0.5 * a3[2] * t * t, a3[1] + a3[2] * t, a3[2]])
            o = _out(tr.f_sup, (qj + qdj * t + 0.5 * qddj * t * t, qdj + qddj * t, qddj, a, PRM))
            return o["q"], o["qd"], o["qdd"]
        (q0, qd0, qdd0), (qp, qdp, _), (qm, qdm, _) = at(0.0), at(h), at(-h)
        np.testing.assert_allclose((qp - qm) / (2 * h), qd0, rtol=0,
                                   atol=1e-7 * max(1.0, np.max(np.abs(qd0))))
        np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd0, rtol=0,
                                   atol=1e-6 * max(1.0, np.max(np.abs(qdd0))))
        H = 1e-4   # second difference of q itself (round-off ~ eps/H^2)
        (qP, _, _), (qM, _, _) = at(H), at(-H)
        np.testing.assert_allclose((qP - 2 * q0 + qM) / H ** 2, qdd0, rtol=0,
                                   atol=1e-4 * max(1.0, np.max(np.abs(qdd0))))


def test_support_foot_sole_rests_on_the_ground(tr, pinm):
    """The contact point is on the ground (y = 0) at the placement (u_ref - s(alpha) along the
    heading psi0, lateral z0), it is the sole point c(alpha) of the calcaneus, the sole is tangent to
    the ground there and lies above it elsewhere, and the foot has pitch alpha, heading psi0, roll 0."""
    foot = tr.sk.feet["right"]
    u_ref, z0, psi0 = PRM
    betas = np.linspace(-0.6, 0.6, 25)
    sole = np.array([tr.sole.contact_numeric(b)[:2] for b in betas])
    for qj, qdj, qddj, a3 in states(support_inputs, tr, 5):
        o = _out(tr.f_sup, (qj, qdj, qddj, a3, PRM))
        oMi, _ = link_frame(tr, pinm, o["q"], o["qd"], foot.link)
        c = o["contact"]
        assert abs(c[1]) < 1e-12
        cx, cy, s = tr.sole.contact_numeric(a3[0])
        np.testing.assert_allclose(c, [u_ref - s * np.cos(psi0), 0.0, z0 + s * np.sin(psi0)], atol=1e-12)
        np.testing.assert_allclose(seg_point_world(oMi, foot, np.array([cx, cy, 0.0])), c, atol=1e-10)
        R_seg = oMi.rotation @ foot.X_link_seg[:3, :3]
        # orientation: R = Ry(psi0) Rz(alpha): z axis horizontal (no roll), x axis pitched by alpha
        assert abs(R_seg[1, 2]) < 1e-10                            # roll 0
        np.testing.assert_allclose(R_seg[1, 0], np.sin(a3[0]), atol=1e-10)  # pitch
        np.testing.assert_allclose(np.arctan2(-R_seg[2, 0], R_seg[0, 0]), psi0, atol=1e-10)  # heading
        n_world = R_seg @ np.array([-np.sin(a3[0]), -np.cos(a3[0]), 0.0])     # sole outward normal
        np.testing.assert_allclose(n_world, [0.0, -1.0, 0.0], atol=1e-10)
        ys = np.array([seg_point_world(oMi, foot, np.array([x, y, 0.0]))[1] for x, y in sole])
        assert np.all(ys > -1e-10), ys.min()                      # convex sole: no penetration


# ------------------------------------------------------------------------------------------------
# 3. flight node

def test_flight_node_is_ballistic(tr, pinm):
    m, perm, d = pinm
    g = np.asarray(GRAVITY, float)
    for args in states(flight_inputs, tr, 6):
        o = _out(tr.f_fl, args)
        c_to, v_to, tt = args[6], args[7], args[8]
        q, qd, qdd = o["q"], o["qd"], o["qdd"]
        np.testing.assert_array_equal(q[3:6], args[0])
        np.testing.assert_array_equal(q[6:], args[3])
        tau = rnea(tr, pinm, q, qd, qdd)
        W = tr.weight
        assert np.max(np.abs(tau[:3])) < 1e-9 * W                       # translational EOM hold
        np.testing.assert_allclose(o["rot_residual"], tau[3:6] / W, rtol=0, atol=1e-10)
        np.testing.assert_allclose(o["tau"], tau[6:], rtol=0, atol=1e-8 * max(W, np.abs(tau).max()))
        np.testing.assert_allclose(o["grf"], 0.0, atol=1e-9 * W)
        pin.centerOfMass(m, d, q[perm], qd[perm], qdd[perm])
        np.testing.assert_allclose(d.com[0], c_to + v_to * tt + 0.5 * g * tt ** 2, atol=1e-12)
        np.testing.assert_allclose(d.vcom[0], v_to + g * tt, atol=1e-10)
        np.testing.assert_allclose(d.acom[0], g, atol=1e-9)


def test_flight_com_follows_the_parabola_along_a_trajectory(tr, pinm):
    """Finite differences of the flight node's q along a path of the joints/pelvis angles and time:
    qd, qdd are the time derivatives of q (so the COM parabola is a property of the motion)."""
    h = 1e-5
    for th, thd, thdd, qj, qdj, qddj, c_to, v_to, t0 in states(flight_inputs, tr, 7)[:3]:
        def at(t):
            a = (th + thd * t + 0.5 * thdd * t * t, thd + thdd * t, thdd,
                 qj + qdj * t + 0.5 * qddj * t * t, qdj + qddj * t, qddj, c_to, v_to, t0 + t)
            o = _out(tr.f_fl, a)
            return o["q"], o["qd"], o["qdd"]
        (_, qd0, qdd0), (qp, qdp, _), (qm, qdm, _) = at(0.0), at(h), at(-h)
        np.testing.assert_allclose((qp - qm) / (2 * h), qd0, rtol=0, atol=1e-7 * max(1, np.abs(qd0).max()))
        np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd0, rtol=0, atol=1e-6 * max(1, np.abs(qdd0).max()))


# ------------------------------------------------------------------------------------------------
# 4. stance ground reaction = rate of linear momentum - gravity; moment = rate of angular momentum

def test_support_grf_is_rate_of_momentum(tr, pinm):
    m, perm, d = pinm
    M = tr.sk.total_mass
    g = np.asarray(GRAVITY, float)
    for qj, qdj, qddj, a3 in states(support_inputs, tr, 8):
        o = _out(tr.f_sup, (qj, qdj, qddj, a3, PRM))
        q, qd, qdd = o["q"][perm], o["qd"][perm], o["qdd"][perm]
        pin.centerOfMass(m, d, q, qd, qdd)
        c, vc, ac = d.com[0].copy(), d.vcom[0].copy(), d.acom[0].copy()
        np.testing.assert_allclose(o["grf"], M * (ac - g), rtol=0, atol=1e-9 * tr.weight)
        np.testing.assert_allclose(o["com"], c, atol=1e-12)
        np.testing.assert_allclose(o["com_d"], vc, atol=1e-10)
        dhg = pin.computeCentroidalMomentumTimeVariation(m, d, q, qd, qdd)
        np.testing.assert_allclose(o["m_o"], dhg.angular + np.cross(c, o["grf"]), rtol=0,
                                   atol=1e-9 * tr.weight)


# ------------------------------------------------------------------------------------------------
# 5. mirror symmetry

def test_mirrored_support_state_is_a_left_stance(tr, pinm):
    """sk.mirror of a right-support state puts the left calcaneus' mirrored sole point at the mirror
    image of the right contact point, at rest, with the mirrored foot orientation."""
    sk = tr.sk
    fr, fl = sk.feet["right"], sk.feet["left"]
    for qj, qdj, qddj, a3 in states(support_inputs, tr, 9)[:3]:
        o = _out(tr.f_sup, (qj, qdj, qddj, a3, PRM))
        oMr, _ = link_frame(tr, pinm, o["q"], o["qd"], fr.link)
        X = fr.X_link_seg
        p_seg = X[:3, :3].T @ (oMr.actInv(o["contact"]) - X[:3, 3])     # contact in right calcaneus frame
        qm, qdm = sk.mirror(o["q"]), sk.mirror(o["qd"])
        oMl, v = link_frame(tr, pinm, qm, qdm, fl.link)
        c_left = seg_point_world(oMl, fl, S_MIRROR @ p_seg)
        np.testing.assert_allclose(c_left, S_MIRROR @ o["contact"], atol=1e-10)
        v_point = v.linear + np.cross(v.angular, c_left - oMl.translation)
        assert np.max(np.abs(v_point)) < 1e-9 * max(1.0, np.abs(v.angular).max())
        R_r = oMr.rotation @ X[:3, :3]
        R_l = oMl.rotation @ fl.X_link_seg[:3, :3]
        np.testing.assert_allclose(R_l, S_MIRROR @ R_r @ S_MIRROR, atol=1e-10)


# ------------------------------------------------------------------------------------------------
# 6. initial guess and lifting

def test_initial_guess_within_bounds_and_lift_is_consistent(tr):
    x0 = tr.initial_guess()
    lbx, ubx = tr._bounds()
    assert x0.shape == lbx.shape == ubx.shape == (sum(tr.sizes()),)
    assert np.all(np.isfinite(x0))
    assert np.all(x0 >= lbx) and np.all(x0 <= ubx)
    nlp, lbx_full, ubx_full, lbg, ubg, names, _ = tr.build()
    X = tr.lift(x0)
    assert X.shape == (nlp["x"].numel(),) == lbx_full.shape == ubx_full.shape
    np.testing.assert_array_equal(X[:len(x0)], x0)
    G = np.array(ca.Function("g", [nlp["x"]], [nlp["g"]])(X)).ravel()
    names = np.array(names)
    assert G.shape == lbg.shape == ubg.shape == names.shape
    # the support clearance rows, node by node: the swing foot's five points clear the ground by
    # swing_clearance_m, the stance foot's toe tip by 0
    lo = lbg[names == "clearance_support"].reshape(len(tr.grid.t_sup), 6)
    assert tr.problem.options.swing_clearance_m == 0.01 and tr.n_swing_points == 5
    assert np.all(lo[:, :5] == 0.01) and np.all(lo[:, 5] == 0.0)
    assert np.all(lbg[names == "clearance_flight"] == 0.0)
    assert np.all(np.isfinite(G))
    for row in ("lift_support", "lift_flight", "takeoff_com_state", "lift_support_pelvis",
                "lift_support_dynamics", "lift_flight_pelvis", "lift_flight_dynamics"):
        sel = names == row
        assert sel.any()
        assert np.max(np.abs(G[sel])) < 1e-9, (row, np.max(np.abs(G[sel])))
    for row in ("symmetry_q", "symmetry_qd"):
        assert (names == row).sum() == tr.nq
    # the guess places the pelvis at x = 0 at strike
    assert abs(G[names == "origin"][0]) < 1e-12
    J = float(ca.Function("f", [nlp["x"]], [nlp["f"]])(X))
    assert np.isfinite(J) and J > 0


# ------------------------------------------------------------------------------------------------
# 7. time grid

@pytest.mark.parametrize("T, t_s, n", [(0.4, 0.301225, 51), (0.4, 0.2, 51), (0.5, 0.3, 101),
                                       (0.37, 0.25, 51), (0.4, 0.4 * 30 / 50, 51)])
def test_grid(T, t_s, n):
    gr = make_grid(T, t_s, n)
    assert gr.T == T and gr.t_s == t_s and gr.t_f == pytest.approx(T - t_s)
    assert len(gr.t) == n and gr.t[0] == 0.0 and gr.t[-1] == T
    np.testing.assert_allclose(np.diff(gr.t), T / (n - 1), rtol=1e-12)
    assert gr.t_sup[0] == 0.0 and gr.t_sup[-1] == t_s            # support ends exactly at t_s
    assert gr.t_fl[0] == t_s and gr.t_fl[-1] == T                # flight starts exactly at t_s
    assert np.all(np.diff(gr.t_sup) > 0) and np.all(np.diff(gr.t_fl) > 0)
    assert np.all(gr.t_sup <= t_s) and np.all(gr.t_fl >= t_s)
    nodes = np.concatenate([gr.t_sup, gr.t_fl])
    eps = 1e-9 * T
    assert all(np.min(np.abs(nodes - t)) <= eps for t in gr.t)   # every sample is a node
    assert all(np.min(np.abs(gr.t - t)) <= eps for t in nodes if t != t_s)  # and nothing else
    np.testing.assert_array_equal(gr.sample_in_support, gr.t <= t_s + eps)
    assert len(gr.t_sup) + len(gr.t_fl) == n + 1 + (0 if np.any(np.abs(gr.t - t_s) <= eps) else 1)


@pytest.mark.parametrize("n_nodes, k", [(22, 7), (20, 7), (8, 7), (8, 2), (29, 7), (201, 27)])
def test_support_nodes_hold_every_knot_and_split_each_knot_interval_evenly(n_nodes, k):
    """The support nodes include the k + 1 knots of a uniform knot vector (so no node interval straddles
    a knot, where the third derivative of every DOF jumps), split every knot interval uniformly, and
    share the node intervals out as evenly as the count allows."""
    t_s = 0.301225
    t = support_nodes(t_s, n_nodes, k)
    assert len(t) == n_nodes and t[0] == 0.0 and t[-1] == t_s and np.all(np.diff(t) > 0)
    knots = np.linspace(0.0, t_s, k + 1)
    at = [int(np.argmin(np.abs(t - kn))) for kn in knots]
    np.testing.assert_allclose(t[at], knots, rtol=0, atol=1e-15)
    per = np.diff(at)
    assert per.sum() == n_nodes - 1 and per.max() - per.min() <= 1
    for i in range(k):
        np.testing.assert_allclose(np.diff(t[at[i]:at[i + 1] + 1]), t_s / k / per[i], rtol=1e-9)


def test_the_transcription_puts_a_support_node_on_every_knot_of_the_support_splines(tr):
    """paper-normal's support splines (10 control points: 7 knot intervals) and its 22 support nodes."""
    t_s = tr.grid.t_s
    knots = np.unique(tr.knots_s) * t_s
    assert len(knots) == 8 and len(tr.grid.t_sup) == 22       # 3 node intervals per knot interval
    assert all(np.min(np.abs(tr.grid.t_sup - kn)) < 1e-12 for kn in knots)


def test_fewer_support_nodes_than_knots_are_rejected_naming_the_field():
    with pytest.raises(ValueError, match="n_support_nodes must be at least n_ctrl_support - 2 = 13"):
        SolverOptions(n_ctrl_support=15, n_support_nodes=12)
    SolverOptions(n_ctrl_support=15, n_support_nodes=13)     # 13 knots, one node on each
    # uniform nodes (the placement before formulation 2026-12-21.1) need not hold the knots
    SolverOptions(n_ctrl_support=15, n_support_nodes=12, support_nodes_on_knots=False)
    np.testing.assert_allclose(make_grid(0.4, 0.3, 51, 20).t_sup, np.linspace(0.0, 0.3, 20))


def test_strain_limited_stance_spring_is_the_linear_one_at_small_deflection_and_bounded_beyond():
    """``stance_spring_limit_knee_deg`` / ``_ankle_deg`` (the default): the passive moment ``-k d tanh(dq / d)`` has the
    linear spring's stiffness at the rest angle (first-order identity, checked by its derivative), is
    odd in the deflection, and never exceeds ``k d`` in magnitude; without a limit it is ``-k dq``
    exactly."""
    k, dk, da = 5.0, 18.0, 15.0
    opts = RunningProblem.preset("paper-normal").options.model_copy(
        update={"stance_spring_limit_knee_deg": dk, "stance_spring_limit_ankle_deg": da})
    lim = Transcription(RunningProblem.preset("paper-normal", options=opts))
    lin = Transcription(RunningProblem.preset("paper-normal", options=opts.model_copy(
        update={"stance_spring_limit_knee_deg": None, "stance_spring_limit_ankle_deg": None})))
    m = lim.sk.total_mass
    qj, q_rest = ca.SX.sym("qj", lim.nj), ca.SX.sym("q_rest", 2)
    f_lim = ca.Function("p", [qj, q_rest], [lim._passive(qj, q_rest)])
    f_lin = ca.Function("p", [qj, q_rest], [lin._passive(qj, q_rest)])
    jk, ja = lim.sk.index("knee_angle_r") - 6, lim.sk.index("ankle_angle_r") - 6
    dfdq = ca.Function("d", [qj, q_rest], [ca.jacobian(lim._passive(qj, q_rest), qj)])
    rest = np.array([0.4, 0.1])
    q0 = np.zeros(lim.nj)
    q0[jk], q0[ja] = rest
    J = np.array(dfdq(q0, rest))
    assert J[jk, jk] == pytest.approx(-k * m, rel=1e-12) and J[ja, ja] == pytest.approx(-k * m, rel=1e-12)
    for j, d, i in ((jk, dk, 0), (ja, da, 1)):
        for dq in np.radians([-80.0, -20.0, -2.0, 1e-3, 2.0, 20.0, 80.0]):
            q = q0.copy()
            q[j] = rest[i] + dq
            p_lim, p_lin = float(f_lim(q, rest)[j]), float(f_lin(q, rest)[j])
            assert p_lin == pytest.approx(-k * m * dq, rel=1e-12)
            assert abs(p_lim) < k * m * np.radians(d)
            assert np.sign(p_lim) == -np.sign(dq) and abs(p_lim) <= abs(p_lin)
            q2 = q0.copy()
            q2[j] = rest[i] - dq
            assert float(f_lim(q2, rest)[j]) == pytest.approx(-p_lim, rel=1e-12)


def test_for_problem_rebuilds_the_cost_when_a_cost_option_differs():
    """The spring continuation's second stage reuses the first stage's node functions
    (``Transcription.for_problem``): its cost functions must be those a fresh transcription of the
    second stage's problem builds, and the first stage's must stay its own."""
    base = RunningProblem.preset("paper-normal")
    lin_opts = base.options.model_copy(update={"stance_spring_limit_knee_deg": None, "stance_spring_limit_ankle_deg": None})
    lin = Transcription(base.model_copy(update={"options": lin_opts}))
    fresh = Transcription(base)
    reused = lin.for_problem(base)
    rng = np.random.default_rng(3)
    for _ in range(5):
        args = [rng.normal(scale=0.5, size=fresh.g_sup_cost.size_in(i)) for i in range(fresh.g_sup_cost.n_in() - 1)]
        theta = fresh.theta_value
        want = float(fresh.g_sup_cost(*args, theta))
        assert float(reused.g_sup_cost(*args, theta)) == pytest.approx(want, rel=1e-12)
        assert float(lin.g_sup_cost(*args, theta)) != pytest.approx(want, rel=1e-6)
    other = base.model_copy(update={"backpack_kg": 5.0})     # another body: not a for_problem change
    with pytest.raises(ValueError, match="for_problem"):
        lin.for_problem(other)
