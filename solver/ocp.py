"""Transcription of one periodic, symmetric running step into an NLP (paper eqs. 22-27).

The step runs from right-foot strike (t = 0) to left-foot strike (t = T): a right support phase of
duration ``t_s`` and a flight phase of duration ``t_f`` (``T = t_s + t_f``, from :mod:`solver.gait`).

Design vector (all blocks concatenated column-major, in this order)
    ``Ps``  (nj + 1) x ns   support-phase control points: the nj joint DOFs (``dof_names[6:]``) and
                            the stance foot's pitch ``alpha`` on the rolling sole (:mod:`solver.contact`)
    ``Pf``  (3 + nj) x nf   flight-phase control points: pelvis_tilt/_list/_rotation and the nj joints
    ``prm`` 3               stance-foot placement: ``u_ref`` (fore-aft), ``z0`` (lateral), heading ``psi0``
Each row of ``Ps``/``Pf`` is a clamped cubic B-spline (eqs. 1-6) in the phase's normalized time; the
convex-hull property of B-splines makes the joint-limit bounds on the control points hold for the
whole profile, not only at nodes.

Where the global DOFs come from (so that no constraint over-determines the splines)
    *Support*: the tree is effectively rooted at the stance foot.  The foot rolls without slip on its
    sole (pitch ``alpha``, roll 0, heading ``psi0``), so its pose is a closed-form function of
    ``alpha``; the pelvis pose follows by inverting the stance leg's chain, and its rates by
    algorithmic differentiation.  Contact (foot fixed where it landed, zero velocity of the contact
    point, eq. 24) holds by construction at every instant, with no equality constraints.  The ground
    reaction wrench is then *exactly* the root wrench of the inverse dynamics (eqs. 16-21), so the
    global DOFs' generalized forces vanish identically; the ZMP/CoP (eqs. 20, 25) and yaw moment
    (eqs. 26-27) follow from it.
    *Flight*: the COM moves on the ballistic parabola fixed by the take-off state, so the pelvis
    translation is ``c(t) - COM_offset(orientation, joints)`` in closed form and the three
    translational equations of motion hold identically at every instant.  Only the three rotational
    ones (angular momentum conserved) are equality constraints, at every flight node.
    Consequently the vertical impulse over the step equals body weight x step time exactly.

Freedoms against equalities (lower26, defaults: nj = 20, ns = 10, nf = 8, 51 samples of which ~13
in flight, 20 support nodes)
    design: 21*10 + 23*8 + 3 = 397 variables.  Equalities on them: take-off continuity C2 of 20
    joints (60) and of the 3 pelvis angles (9), zero GRF at take-off (3), periodic-symmetric end state
    q and qd (2 x 26 = 52), pelvis_tx(0) = 0 (1), rotational flight dynamics 3 x 14 nodes (42):
    167 < 397, and none of them is a per-node kinematic equality on a globally splined DOF.
    Inequalities at every support node: normal force >= F_MIN_BW, friction pyramid, CoP within the
    band around the rolling contact line (ZMP, eqs. 20/25), |free yaw moment| <= c Fy (ZYM, eqs.
    26-27); at every node, ground clearance of every foot point.
    The NLP adds lifted node variables (q, qd, qdd per node, take-off COM state) with as many linear
    equalities, and the stages of each node's physics (pelvis motion, joint torques, ground wrench) with
    as many nonlinear ones, which leaves the count above unchanged (see :meth:`Transcription.build`).
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import bspline, compiled, stopping
from .contact import ALPHA_REF, Sole
from .dynamics import _c, center_of_mass, chain_transform, inverse_dynamics, link_poses, time_derivatives
from .anthropometry import HIP_JOINT_HALF_SPACING_FRAC as A_HIP
from .model import GRAVITY, Skeleton, build_skeleton
from .guess import fit_support
from .nodal import NodeGroup, build_nodal, derivative_functions
from .params import parametric_skeleton, rigid_inverse
from .problem import RunningProblem

ALPHA_BOUNDS = (-1.2, 0.6)
STANCE_SPRING_DOFS = ("knee_angle_r", "ankle_angle_r")   # passive springs of the stance leg
QDD_REF = 100.0    # rad/s^2, reference joint acceleration of the regularization term
# The NLP is solved for a body of this mass (the default subject's), with the backpack scaled in
# proportion, and its forces and torques scaled to the subject's mass afterwards (mass_scale).  Without a
# change of height, sex or pack ratio the problem is exactly similar in mass: every mass and inertia of
# the model (de Leva's fractions, the pack box), every spring (per kg) and the ground force scale with
# it, and the cost, the constraints and the NLP's lifted variables are in body weights.  Solved at each
# subject's own mass, the rounding differed with the mass, and which local optimum Ipopt reached with it
# (measured 2026-12-22, paper-normal on a coarse grid: 60 kg and 120 kg, a power-of-two ratio, identical to
# the last bit; 60 kg and 90 kg, 106 against 206 iterations to optima 7 % apart).  Solved at the
# reference mass, two subjects who differ in mass only get the same gait, torques in proportion.
MASS_REF_KG = 75.0
F_MIN_BW = 0.05              # minimum normal force during support (body weights), take-off excepted   # foot pitch on the sole: pivot on the ball (heel up) .. heel strike


def _ry(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rz(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def pelvis_euler(R):
    """(tilt, list, rotation) of R = Rz(tilt) Rx(list) Ry(rotation) (the pelvis rows' order)."""
    return ca.vertcat(ca.atan2(-R[0, 1], R[1, 1]), ca.asin(R[2, 1]), ca.atan2(-R[2, 0], R[2, 2]))


@dataclass
class Grid:
    T: float
    t_s: float
    t_f: float
    t: np.ndarray           # output samples (uniform, both ends)
    t_sup: np.ndarray       # support nodes (samples <= t_s, plus t_s)
    t_fl: np.ndarray        # flight nodes (t_s, then samples > t_s)
    sample_in_support: np.ndarray  # bool per sample


def make_grid(T: float, t_s: float, n: int, n_support_nodes: int | None = None,
              n_knot_intervals: int | None = None) -> Grid:
    """Uniform output samples; flight nodes are the flight samples (so the rotational equations of
    motion hold exactly at every sample); support nodes are the support samples, or, if
    ``n_support_nodes`` is given, that many nodes (the equations of motion hold in support by
    construction at any time, so the support nodes only carry the contact inequalities and the cost).

    With ``n_knot_intervals`` (the support splines' knot intervals, uniform in time) those nodes
    include every knot and split each knot interval uniformly, the ``n_support_nodes - 1`` node
    intervals shared out as evenly as the count allows (the later knot intervals, towards push-off,
    get the remainder).  Why the knots: between two knots every DOF is one cubic, so q, qd and qdd, and
    with them the ground reaction wrench and the CoP, are smooth there; at a knot the third derivative
    jumps and the CoP can turn a corner.  With uniform nodes that straddle the knots the optimum put
    those corners between the nodes, where the contact rules are not imposed (measured on paper-normal,
    20 uniform nodes, 7 knot intervals: the CoP up to 6.4 cm beyond its band between two nodes, right
    after a knot; with 22 nodes, 3 per knot interval, 1.9 mm; with 23 uniform, 1.3 cm;
    docs/gait-quality.md, "Support nodes on the knots")."""
    t = np.linspace(0.0, T, n)
    eps = 1e-9 * T
    sup = t[t <= t_s + eps]
    t_sup = sup if abs(sup[-1] - t_s) <= eps else np.append(sup, t_s)
    t_sup[-1] = t_s
    if n_support_nodes is not None:
        t_sup = support_nodes(t_s, n_support_nodes, n_knot_intervals)
    t_fl = np.concatenate([[t_s], t[t > t_s + eps]])
    return Grid(T, t_s, T - t_s, t, t_sup, t_fl, t <= t_s + eps)


def support_nodes(t_s: float, n_nodes: int, n_knot_intervals: int | None = None) -> np.ndarray:
    """``n_nodes`` support node times on [0, t_s]: uniform, or (``n_knot_intervals`` given) every knot
    of a uniform knot vector and each knot interval split uniformly (see :func:`make_grid`)."""
    if n_knot_intervals is None:
        return np.linspace(0.0, t_s, n_nodes)
    k = n_knot_intervals
    if n_nodes - 1 < k:
        raise ValueError(f"{n_nodes} support nodes cannot hold the {k + 1} knots of {k} knot intervals")
    per = np.full(k, (n_nodes - 1) // k)
    per[k - (n_nodes - 1) % k:] += 1
    knots = np.linspace(0.0, t_s, k + 1)
    pts = [np.linspace(knots[i], knots[i + 1], per[i] + 1)[:-1] for i in range(k)]
    out = np.concatenate(pts + [[t_s]])
    out[0], out[-1] = 0.0, t_s
    return out


def _uniform_knot_intervals(n_ctrl: int) -> int:
    """The knot intervals of the support splines' own knot vector (``bspline.clamped_knots(n_ctrl)``, as
    the transcription builds them), which must be uniform: :func:`support_nodes` places the nodes on
    ``linspace(0, t_s, k + 1)``, the same knots within rounding (1 ulp), and that arithmetic is kept
    because the solves are rounding-sensitive (2026-12-22: the knot times as ``t_s * u`` instead, 1 ulp
    apart, moved one robustness case from a flexed to a stiff-legged swing at +55 % cost;
    docs/gait-quality.md, "Which optimum a solve reaches is rounding-sensitive").
    Knots with breakpoints would need nodes placed on them; this refuses them rather than drift."""
    u = np.unique(bspline.clamped_knots(n_ctrl))
    k = len(u) - 1
    if not np.allclose(np.diff(u), 1.0 / k, rtol=0, atol=1e-12):
        raise ValueError("the support nodes on the knots need uniform knots")
    return k


def _trapezoid_weights(t):
    w = np.zeros(len(t))
    d = np.diff(t)
    w[:-1] += d / 2
    w[1:] += d / 2
    return w


class Transcription:
    """Builds the NLP of a :class:`RunningProblem` (the data the CasADi graph is built from)."""

    def __init__(self, problem: RunningProblem):
        self.problem = problem
        o = problem.options
        # the subject's body (the result's model, URDF and masses) and the body the NLP is built for: the
        # same scaled to MASS_REF_KG (mass_scale: subject / reference, for every mass, force and torque)
        self.subject_sk = build_skeleton(problem.model, problem.height_m, problem.mass_kg, problem.sex,
                                         problem.backpack_kg)
        self.mass_scale = problem.mass_kg / MASS_REF_KG
        self.sk = sk = self.subject_sk if problem.mass_kg == MASS_REF_KG else build_skeleton(
            problem.model, problem.height_m, MASS_REF_KG, problem.sex,
            problem.backpack_kg * MASS_REF_KG / problem.mass_kg)
        self.timing = problem.timing()
        self.grid = make_grid(self.timing.step_time_s, self.timing.support_time_s, o.n_samples,
                              o.n_support_nodes, n_knot_intervals=(_uniform_knot_intervals(o.n_ctrl_support)
                                                                    if o.support_nodes_on_knots else None))
        self.nq, self.nj = sk.nq, sk.nq - 6
        self.ns, self.nf = o.n_ctrl_support, o.n_ctrl_flight
        self.weight = sk.total_mass * 9.81
        self.knots_s = bspline.clamped_knots(self.ns)
        self.knots_f = bspline.clamped_knots(self.nf)
        self.foot_r, self.foot_l = sk.feet["right"], sk.feet["left"]
        self.sole = Sole(self.foot_r.ankle_height, self.foot_r.heel_x, self.foot_r.ball_x)
        self._compiled, self._node_jac = None, {}
        # the node functions are built once, with the body's numbers as their last input (solver.params:
        # one compiled NLP code per model); the results' f_sup / f_fl have this subject's numbers bound
        psk, P = parametric_skeleton(sk)
        self.theta, self.theta_value = P.vector, P.numeric
        pr = psk.feet["right"]
        self._parametric = (psk, pr, psk.feet["left"], Sole(pr.ankle_height, pr.heel_x, pr.ball_x),
                            psk.total_mass * 9.81)
        # (a solve's should_stop is asked between the two, solver.stopping)
        self._with_parametric_body(lambda: (self._build_node_functions(), stopping.check(),
                                            self._build_nlp_node_functions()))
        self.f_sup, self.f_fl = self._bind_body(self.f_sup), self._bind_body(self.f_fl)

    def _with_parametric_body(self, build):
        """Run ``build()`` with the body's numbers as symbols (as the node functions are built)."""
        numeric = (self.sk, self.foot_r, self.foot_l, self.sole, self.weight)
        self.sk, self.foot_r, self.foot_l, self.sole, self.weight = self._parametric
        try:
            build()
        finally:
            self.sk, self.foot_r, self.foot_l, self.sole, self.weight = numeric

    # options that only the NLP's assembly and Ipopt read, not the node functions, the body or the grid
    ASSEMBLY_OPTIONS = ("n_flight_dynamics_nodes", "max_iter", "max_wall_time_s", "swing_clearance_m")
    # options that only the cost's node functions read (rebuilt by for_problem)
    COST_OPTIONS = ("stance_spring_limit_knee_deg", "stance_spring_limit_ankle_deg")

    def for_problem(self, problem: RunningProblem) -> "Transcription":
        """This transcription for ``problem``, which may differ from this one's problem only in
        :attr:`ASSEMBLY_OPTIONS` and :attr:`COST_OPTIONS` (the second stage of the flight or the spring
        continuation): the body, the grid and the node functions are shared (the cost's node functions
        are rebuilt if a cost option differs), so only :meth:`build` runs again (building the node
        functions took 0.33 s of paper-backpack's 0.6 s second-stage build)."""
        def rest(p):
            d = p.model_dump()
            d["options"] = {k: v for k, v in d["options"].items()
                            if k not in self.ASSEMBLY_OPTIONS + self.COST_OPTIONS}
            return d
        if rest(problem) != rest(self.problem):
            raise ValueError("for_problem: the problems differ in more than the assembly and cost options")
        tr = copy.copy(self)
        tr.problem = problem
        if any(getattr(problem.options, k) != getattr(self.problem.options, k) for k in self.COST_OPTIONS):
            tr._node_jac = {k: v for k, v in self._node_jac.items() if not k.endswith("_cost")}
            th_in, th_nm = tr._theta_input()
            tr._with_parametric_body(lambda: tr._build_cost_functions(th_in, th_nm))
        return tr

    # ---------------------------------------------------------------------------------------------
    def _foot_points(self, foot):
        """Ground-clearance points of a foot: heel and ball (medial, lateral) on the sole, toe tip."""
        hx, hy, _ = self.sole.contact_at(ALPHA_REF)
        bx, by, _ = self.sole.contact_at(-ALPHA_REF)

        def apply(X, v):
            if isinstance(X, ca.SX):          # the body's numbers as symbols (solver.params)
                return ca.mtimes(X, ca.vertcat(*v, 1))[:3]
            return (X @ np.array([*v, 1.0]))[:3]
        pts = []
        for x, y, w in ((hx, hy, foot.half_width_heel), (bx, by, foot.half_width_ball)):
            for zz in (-w, w):
                pts.append((foot.link, apply(foot.X_link_seg, [x, y, zz])))
        tip = foot.toe_tip
        pts.append((foot.toes_link, apply(foot.X_toes_link_seg, [tip[0], tip[1], tip[2]])))
        return pts

    def _heights(self, q, points):
        Rs, ps = link_poses(self.sk, q)
        return ca.vertcat(*[(ps[l] + ca.mtimes(Rs[l], _c(p)))[1] for l, p in points])

    @property
    def _arm_swing(self) -> bool:
        """The paper's full-body case: elbow start constraints and the running elbow range."""
        return self.problem.arm_swing and self.problem.model == "full55"

    def _contact_point(self, alpha, prm):
        """World position of the stance foot's rolling contact point: placed at (u_ref, 0, z0) when the
        sole's arc length is 0, rolled back along the heading psi0 by the arc length s(alpha)."""
        u_ref, z0, psi0 = prm[0], prm[1], prm[2]
        s = self.sole.contact(alpha)[2]
        return ca.vertcat(u_ref, 0, z0) + ca.mtimes(_ry(psi0), ca.vertcat(-s, 0, 0))

    def _contact_rules(self, Fh, Mh, alpha, prm):
        """Support-phase inequalities (all >= 0) of the stance foot's ground wrench ``Fh`` (body weights)
        and moment ``Mh`` about the world origin (body weights x m): normal force >= F_MIN_BW, friction
        pyramid, CoP within the band around the rolling contact line (ZMP, eqs. 20/25), free yaw moment
        bounded (ZYM, eqs. 26-27).

        During support (take-off node excepted) the foot is loaded with at least F_MIN_BW body weights:
        the multiplied CoP/yaw forms, (bound * Fy - moment) >= 0, are then non-degenerate (as Fy -> 0
        they would all become active with vanishing gradients and unload the leg)."""
        o = self.problem.options
        psi0 = prm[2]
        contact_w = self._contact_point(alpha, prm)
        ch = ca.vertcat(contact_w[0], contact_w[2])
        pF = ca.vertcat(Mh[2] - ch[0] * Fh[1], -Mh[0] - ch[1] * Fh[1])   # (CoP - contact) * Fy
        e_h = ca.vertcat(ca.cos(psi0), -ca.sin(psi0))
        e_l = ca.vertcat(ca.sin(psi0), ca.cos(psi0))
        a_h, a_l = ca.dot(pF, e_h), ca.dot(pF, e_l)
        yawF = Mh[1] * Fh[1] + Mh[0] * Fh[0] + Mh[2] * Fh[2]           # free yaw moment x Fy
        mu, band = o.friction_mu, o.cop_band_m
        wl = 0.5 * (self.foot_r.half_width_heel + self.foot_r.half_width_ball)
        cy_ = o.yaw_moment_per_newton_m
        return ca.vertcat(Fh[1] - F_MIN_BW, mu * Fh[1] - Fh[0], mu * Fh[1] + Fh[0], mu * Fh[1] - Fh[2],
                          mu * Fh[1] + Fh[2], band * Fh[1] - a_h, band * Fh[1] + a_h,
                          wl * Fh[1] - a_l, wl * Fh[1] + a_l,
                          cy_ * Fh[1] ** 2 - yawF, cy_ * Fh[1] ** 2 + yawF)

    def _build_node_functions(self):
        sk, nj, W = self.sk, self.nj, self.weight
        qj, qdj, qddj = ca.SX.sym("qj", nj), ca.SX.sym("qdj", nj), ca.SX.sym("qddj", nj)
        a3 = ca.SX.sym("alpha", 3)
        prm = ca.SX.sym("prm", 3)
        alpha, psi0 = a3[0], prm[2]

        # ---- support: pelvis pose from the rolling stance foot and the inverted stance-leg chain
        cx, cy, _ = self.sole.contact(alpha)
        Rf = ca.mtimes(_ry(psi0), _rz(alpha))
        contact_w = self._contact_point(alpha, prm)
        p_f = contact_w - ca.mtimes(Rf, ca.vertcat(cx, cy, 0))
        X_w_seg = ca.vertcat(ca.horzcat(Rf, p_f), ca.DM([[0, 0, 0, 1]]))
        E = self.foot_r.X_link_seg
        X_w_ankle = ca.mtimes(X_w_seg, _c(rigid_inverse(E)))
        q_chain = ca.vertcat(ca.DM.zeros(6), qj)
        C = chain_transform(sk, q_chain, 5, self.foot_r.link)
        Rc, pc = C[:3, :3], C[:3, 3]
        X_ankle_p5 = ca.vertcat(ca.horzcat(Rc.T, -ca.mtimes(Rc.T, pc)), ca.DM([[0, 0, 0, 1]]))
        X_w_p5 = ca.mtimes(X_w_ankle, X_ankle_p5)
        E5 = next(sg.X_link_seg for sg in sk.segments if sg.name == "pelvis")
        R_pelvis = ca.mtimes(X_w_p5[:3, :3], ca.DM(E5[:3, :3]))
        q_pel = ca.vertcat(X_w_p5[:3, 3], pelvis_euler(R_pelvis))
        x = ca.vertcat(alpha, qj)
        xd = ca.vertcat(a3[1], qdj)
        xdd = ca.vertcat(a3[2], qddj)
        qd_pel, qdd_pel = time_derivatives(q_pel, x, xd, xdd)
        q = ca.vertcat(q_pel, qj)
        qd = ca.vertcat(qd_pel, qdj)
        qdd = ca.vertcat(qdd_pel, qddj)
        tau, F, M = inverse_dynamics(sk, q, qd, qdd, contact_link=self.foot_r.link)
        g_contact = self._contact_rules(F / W, M / W, alpha, prm)
        # ground-clearance points: in support the swing foot's and the stance foot's toe tip, in flight both feet
        pts_l = self._foot_points(self.foot_l)
        self.points_sup = pts_l + self._foot_points(self.foot_r)[-1:]
        self.n_swing_points = len(pts_l)      # the support heights' first rows: the swinging foot's points
        self.points_fl = self._foot_points(self.foot_r) + pts_l
        heights = self._heights(q, self.points_sup)
        com = center_of_mass(sk, q)
        com_d, _ = time_derivatives(com, ca.vertcat(x, prm), ca.vertcat(xd, ca.DM.zeros(3)),
                                    ca.vertcat(xdd, ca.DM.zeros(3)))
        self.n_g_contact = g_contact.numel()
        self.f_sup = ca.Function(
            "support_node", [qj, qdj, qddj, a3, prm, self.theta],
            [q, qd, qdd, tau[6:], F, M, g_contact, heights, com, com_d, contact_w],
            ["qj", "qdj", "qddj", "alpha", "prm", "theta"],
            ["q", "qd", "qdd", "tau", "grf", "m_o", "g_contact", "heights", "com", "com_d", "contact"])

        # ---- flight: ballistic COM, pelvis translation in closed form
        th, thd, thdd = ca.SX.sym("th", 3), ca.SX.sym("thd", 3), ca.SX.sym("thdd", 3)
        c_to, v_to, tt = ca.SX.sym("c_to", 3), ca.SX.sym("v_to", 3), ca.SX.sym("tt")
        q0 = ca.vertcat(ca.DM.zeros(3), th, qj)
        off = center_of_mass(sk, q0)          # COM of the body with the pelvis origin at 0
        xf, xfd, xfdd = ca.vertcat(th, qj), ca.vertcat(thd, qdj), ca.vertcat(thdd, qddj)
        off_d, off_dd = time_derivatives(off, xf, xfd, xfdd)
        g = ca.DM(GRAVITY)
        p = c_to + v_to * tt + 0.5 * g * tt ** 2 - off
        pd = v_to + g * tt - off_d
        pdd = g - off_dd
        qf, qdf, qddf = ca.vertcat(p, th, qj), ca.vertcat(pd, thd, qdj), ca.vertcat(pdd, thdd, qddj)
        tau_f, F_f, M_f = inverse_dynamics(sk, qf, qdf, qddf)
        heights_f = self._heights(qf, self.points_fl)
        self.f_fl = ca.Function(
            "flight_node", [th, thd, thdd, qj, qdj, qddj, c_to, v_to, tt, self.theta],
            [qf, qdf, qddf, tau_f[6:], tau_f[3:6] / W, heights_f, F_f, M_f],
            ["th", "thd", "thdd", "qj", "qdj", "qddj", "c_to", "v_to", "tt", "theta"],
            ["q", "qd", "qdd", "tau", "rot_residual", "heights", "grf", "m_o"])

    def _theta_input(self):
        """``([theta], ["theta"])``: the last input of every node function and its name."""
        return [self.theta], ["theta"]

    def _bind_body(self, f: ca.Function) -> ca.Function:
        """``f`` without its last input, the body's numbers, which are this subject's."""
        ins = f.sx_in()[:-1]
        return ca.Function(f.name(), ins, f.call([*ins, ca.DM(self.theta_value)]), f.name_in()[:-1], f.name_out())

    def node_constants(self, K: int) -> list:
        """The constant last input of every NLP node function over ``K`` nodes: the body's numbers."""
        return [ca.repmat(ca.DM(self.theta_value), 1, K)]

    # ---------------------------------------------------------------------------------------------
    def sizes(self):
        nj = self.nj
        return (nj + 1) * self.ns, (3 + nj) * self.nf, 3

    def unpack(self, X):
        a, b, c = self.sizes()
        Ps = ca.reshape(X[:a], self.nj + 1, self.ns)
        Pf = ca.reshape(X[a:a + b], 3 + self.nj, self.nf)
        return Ps, Pf, X[a + b:a + b + c]

    def pack(self, Ps, Pf, prm):
        return np.concatenate([np.asarray(Ps).ravel(order="F"), np.asarray(Pf).ravel(order="F"),
                               np.asarray(prm).ravel()])

    def phase_values(self, Ps, Pf, t_sup=None, t_fl=None):
        """Values and time derivatives of the splines at support/flight times (MX or DM)."""
        gr = self.grid
        t_sup = gr.t_sup if t_sup is None else t_sup
        t_fl = gr.t_fl if t_fl is None else t_fl
        ss, sf = t_sup / gr.t_s, (t_fl - gr.t_s) / gr.t_f
        S = [ca.mtimes(Ps, ca.DM(bspline.basis_matrix(self.knots_s, ss, d).T)) / gr.t_s ** d for d in range(3)]
        Fv = [ca.mtimes(Pf, ca.DM(bspline.basis_matrix(self.knots_f, sf, d).T)) / gr.t_f ** d for d in range(3)]
        return S, Fv

    def evaluate(self, X, t_sup=None, t_fl=None):
        """Node-function outputs over support and flight nodes for design vector X (MX or DM)."""
        gr = self.grid
        t_sup = gr.t_sup if t_sup is None else t_sup
        t_fl = gr.t_fl if t_fl is None else t_fl
        Ps, Pf, prm = self.unpack(X)
        S, Fv = self.phase_values(Ps, Pf, t_sup, t_fl)
        nj, Ks, Kf = self.nj, len(t_sup), len(t_fl)
        sup = self.f_sup.map(Ks)(S[0][:nj, :], S[1][:nj, :], S[2][:nj, :],
                                 ca.vertcat(S[0][nj, :], S[1][nj, :], S[2][nj, :]), ca.repmat(prm, 1, Ks))
        sup = dict(zip(self.f_sup.name_out(), sup))
        # take-off state from the support side at t_s (exactly, not from the last node of a fine grid)
        to = self.f_sup(*[v[:, -1] for v in self._phase_end(Ps)], prm)
        to = dict(zip(self.f_sup.name_out(), to))
        fl = self.f_fl.map(Kf)(Fv[0][:3, :], Fv[1][:3, :], Fv[2][:3, :], Fv[0][3:, :], Fv[1][3:, :],
                               Fv[2][3:, :], ca.repmat(to["com"], 1, Kf), ca.repmat(to["com_d"], 1, Kf),
                               ca.DM(t_fl - gr.t_s).T)
        fl = dict(zip(self.f_fl.name_out(), fl))
        return sup, fl, to

    def _phase_end(self, Ps):
        nj = self.nj
        B = [ca.DM(bspline.basis_matrix(self.knots_s, [1.0], d).T) / self.grid.t_s ** d for d in range(3)]
        V = [ca.mtimes(Ps, b) for b in B]
        return V[0][:nj], V[1][:nj], V[2][:nj], ca.vertcat(V[0][nj], V[1][nj], V[2][nj])

    # ---------------------------------------------------------------------------------------------
    def _stack_nodes(self, S, Fv):
        """Lifted node layout from spline values [value, rate, acceleration]: support rows
        (qj, qdj, qddj, alpha, alphad, alphadd), flight rows (th, thd, thdd, qj, qdj, qddj)."""
        nj = self.nj
        Zs = ca.vertcat(S[0][:nj, :], S[1][:nj, :], S[2][:nj, :], S[0][nj, :], S[1][nj, :], S[2][nj, :])
        Zf = ca.vertcat(Fv[0][:3, :], Fv[1][:3, :], Fv[2][:3, :], Fv[0][3:, :], Fv[1][3:, :], Fv[2][3:, :])
        return Zs, Zf

    # rows of the second lifted block per node: support (pelvis q, qd, qdd; tau / W; F / W, M / W),
    # flight (pelvis translation, rate, acceleration; tau / W); rates in phase-normalized time
    def _n_dyn_rows(self):
        return 18 + self.nj + 6, 9 + self.nj

    def lifted_sizes(self):
        Ks, Kf = len(self.grid.t_sup), len(self.grid.t_fl)
        rs, rf = self._n_dyn_rows()
        return (3 * self.nj + 3) * Ks, (9 + 3 * self.nj) * Kf, 6, rs * Ks, rf * Kf

    def lift(self, x_design: np.ndarray) -> np.ndarray:
        """Full NLP vector (design + lifted node values) consistent with a design vector."""
        X = ca.DM(x_design)
        Ps, Pf, prm = self.unpack(X)
        S, Fv = self.phase_values(Ps, Pf)
        gr = self.grid
        ts_, tf_, W = gr.t_s, gr.t_f, self.weight
        S = [S[d] * ts_ ** d for d in range(3)]
        Fv = [Fv[d] * tf_ ** d for d in range(3)]
        Zs, Zf = self._stack_nodes(S, Fv)
        sup, fl, to = self.evaluate(X)
        Ys = ca.vertcat(sup["q"][:6, :], sup["qd"][:6, :] * ts_, sup["qdd"][:6, :] * ts_ ** 2, sup["tau"] / W,
                        sup["grf"] / W, sup["m_o"] / W)
        Yf = ca.vertcat(fl["q"][:3, :], fl["qd"][:3, :] * tf_, fl["qdd"][:3, :] * tf_ ** 2, fl["tau"] / W)
        parts = [Zs, Zf, ca.vertcat(to["com"], to["com_d"]), Ys, Yf]
        return np.concatenate([np.asarray(x_design).ravel()] + [np.array(ca.vec(v)).ravel() for v in parts])

    def build(self):
        """Returns ``(nlp, lbx, ubx, lbg, ubg, g_names, derivative_options)``.

        The NLP is *lifted*: the per-node inputs (q, qd, qdd of every node, and the take-off COM state)
        are extra variables tied to the control points by linear equalities, and so are the stages of
        each node's physics (the pelvis motion, the joint torques, the ground wrench; see
        :meth:`_build_nlp_node_functions`), tied to their node functions by equalities.  Every nonlinear
        term then depends on one node's variables only and is one stage deep, and the constraints and
        the cost are linear in the node functions' outputs.  That makes it a nodal NLP
        (:mod:`solver.nodal`): its exact gradient, Jacobian and Lagrangian Hessian are assembled from
        small per-node derivative functions (``derivative_options`` are the matching ``nlpsol`` options).
        The lifting adds as many variables as equalities, so the freedom count of the module docstring
        is unchanged.
        """
        sk, nj, gr, W = self.sk, self.nj, self.grid, self.weight
        nd = sum(self.sizes())
        a, b, c, d_, e_ = self.lifted_sizes()
        rs, rf = self._n_dyn_rows()
        Ks, Kf = len(gr.t_sup), len(gr.t_fl)
        X = ca.MX.sym("X", nd + a + b + c + d_ + e_)
        Xd, Zs, Zf, cv, Ys, Yf = ca.vertsplit(X, np.cumsum([0, nd, a, b, c, d_, e_]).tolist())
        Ps, Pf, prm = self.unpack(Xd)
        Zs, Zf = ca.reshape(Zs, 3 * nj + 3, Ks), ca.reshape(Zf, 9 + 3 * nj, Kf)
        Ys, Yf = ca.reshape(Ys, rs, Ks), ca.reshape(Yf, rf, Kf)
        S, Fv = self.phase_values(Ps, Pf)
        lbg, ubg, names = [], [], []

        # lifting (linear).  The lifted rates are stored in phase-normalized time (d/ds, d2/ds2), which
        # keeps all lifted variables O(1) for Ipopt; the node functions get them back in d/dt.
        ts_, tf_ = gr.t_s, gr.t_f
        Ss = [S[d] * ts_ ** d for d in range(3)]
        Ff = [Fv[d] * tf_ ** d for d in range(3)]
        Zs_spline, Zf_spline = self._stack_nodes(Ss, Ff)
        sc_s = ca.DM(np.concatenate([np.ones(nj), np.full(nj, 1 / ts_), np.full(nj, 1 / ts_ ** 2),
                                     [1.0, 1 / ts_, 1 / ts_ ** 2]]))
        sc_f = ca.DM(np.concatenate([np.ones(3), np.full(3, 1 / tf_), np.full(3, 1 / tf_ ** 2), np.ones(nj),
                                     np.full(nj, 1 / tf_), np.full(nj, 1 / tf_ ** 2)]))
        Zs_t = Zs * ca.repmat(sc_s, 1, Ks)
        Zf_t = Zf * ca.repmat(sc_f, 1, Kf)
        sc_ys = ca.DM(np.concatenate([np.ones(6), np.full(6, 1 / ts_), np.full(6, 1 / ts_ ** 2), np.ones(nj + 6)]))
        sc_yf = ca.DM(np.concatenate([np.ones(3), np.full(3, 1 / tf_), np.full(3, 1 / tf_ ** 2), np.ones(nj)]))
        Ys_t = Ys * ca.repmat(sc_ys, 1, Ks)
        Yf_t = Yf * ca.repmat(sc_yf, 1, Kf)
        kr = self.problem.options.stance_knee_rest_deg
        rest = ca.vertcat(*[ca.MX(math.radians(kr)) if (nm == "knee_angle_r" and kr is not None)
                            else Zs_t[sk.index(nm) - 6, 0] for nm in STANCE_SPRING_DOFS])
        qj_s, qdj_s, qddj_s, a3_s = Zs_t[:nj, :], Zs_t[nj:2 * nj, :], Zs_t[2 * nj:3 * nj, :], Zs_t[3 * nj:, :]
        qp_s, qdp_s, qddp_s = Ys_t[0:6, :], Ys_t[6:12, :], Ys_t[12:18, :]
        tau_s, fm_s = Ys_t[18:18 + nj, :], Ys_t[18 + nj:, :]
        prm_s = ca.repmat(prm, 1, Ks)
        th_f, thd_f, thdd_f = Zf_t[0:3, :], Zf_t[3:6, :], Zf_t[6:9, :]
        qj_f, qdj_f, qddj_f = Zf_t[9:9 + nj, :], Zf_t[9 + nj:9 + 2 * nj, :], Zf_t[9 + 2 * nj:, :]
        p_f, pd_f, pdd_f, tau_f = Yf_t[0:3, :], Yf_t[3:6, :], Yf_t[6:9, :], Yf_t[9:, :]
        groups = [
            NodeGroup("sup_kin", self.g_sup_kin, [qj_s, qdj_s, qddj_s, a3_s, prm_s], 5),
            NodeGroup("sup_dyn", self.g_sup_dyn, [qp_s, qdp_s, qddp_s, qj_s, qdj_s, qddj_s], 6),
            NodeGroup("sup_con", self.g_sup_con, [fm_s, a3_s, prm_s], 3),
            NodeGroup("sup_geo", self.g_sup_geo, [qp_s, qdp_s, qj_s, qdj_s], 4),
            NodeGroup("sup_cost", self.g_sup_cost, [tau_s, qj_s, qddj_s, ca.repmat(rest, 1, Ks)], 4,
                      self.r_sup_cost),
            NodeGroup("fl_kin", self.g_fl_kin, [th_f, thd_f, thdd_f, qj_f, qdj_f, qddj_f, ca.repmat(cv[:3], 1, Kf),
                                                ca.repmat(cv[3:], 1, Kf), ca.DM(gr.t_fl - gr.t_s).T], 8),
            NodeGroup("fl_dyn", self.g_fl_dyn, [p_f, pd_f, pdd_f, th_f, thd_f, thdd_f, qj_f, qdj_f, qddj_f], 9),
            NodeGroup("fl_geo", self.g_fl_geo, [p_f, th_f, qj_f], 3),
            NodeGroup("fl_cost", self.g_fl_cost, [tau_f, qj_f, qddj_f], 3, self.r_fl_cost),
        ]
        for g_ in groups:   # the body's numbers, the last input of every node function (solver.params)
            g_.args = [*g_.args, *self.node_constants(g_.K)]

        def assemble(X_, outputs):
            skin, sdyn, scon, sgeo, scost, fkin, fdyn, fgeo, fcost = outputs
            g = []

            def add(expr, lo, hi, name):
                expr = ca.vec(expr)
                g.append(expr)
                k = expr.numel()
                lbg.append(np.broadcast_to(lo, k).astype(float))
                ubg.append(np.broadcast_to(hi, k).astype(float))
                names.extend([name] * k)

            add(Zs - Zs_spline, 0.0, 0.0, "lift_support")
            add(Zf - Zf_spline, 0.0, 0.0, "lift_flight")
            # the stages of the node physics (compared in the lifted, phase-normalized units)
            add(Ys[0:18, :] - ca.vertcat(skin["q_pel"], skin["qd_pel"] * ts_, skin["qdd_pel"] * ts_ ** 2), 0.0, 0.0,
                "lift_support_pelvis")
            add(Ys[18:, :] - ca.vertcat(sdyn["tau"], sdyn["fm"]), 0.0, 0.0, "lift_support_dynamics")
            add(Yf[0:9, :] - ca.vertcat(fkin["p"], fkin["pd"] * tf_, fkin["pdd"] * tf_ ** 2), 0.0, 0.0,
                "lift_flight_pelvis")
            add(Yf[9:, :] - fdyn["tau"], 0.0, 0.0, "lift_flight_dynamics")
            q_s = ca.vertcat(qp_s, qj_s)
            qd_s = ca.vertcat(qdp_s, qdj_s)
            qdd_s = ca.vertcat(qddp_s, qddj_s)
            # the last support node is take-off (t_s)
            add(cv - ca.vertcat(sgeo["com"][:, -1], sgeo["com_d"][:, -1]), 0.0, 0.0, "takeoff_com_state")
            # support: contact wrench physics and clearance (CoP rules at all nodes but strike/take-off)
            soft = self.problem.options.soft_landing
            add(scon["g_contact"][:, 1:-1] if soft else scon["g_contact"][:, :-1], 0.0, np.inf, "contact")
            # the swing foot's points (the first n_swing_points rows, see points_sup) clear the ground by
            # swing_clearance_m: the opposite foot's support is the middle of its swing (the stance toe tip: >= 0)
            c_sw = self.problem.options.swing_clearance_m
            n_sw = self.n_swing_points
            lo_sup = [c_sw] * n_sw + [0.0] * (len(self.points_sup) - n_sw)
            add(sgeo["heights"], np.tile(lo_sup, Ks), np.inf, "clearance_support")
            # the trunk-orientation bounds of the flight splines (solver.anthropometry) hold in support too,
            # where the pelvis orientation follows from the stance leg
            lo, hi = sk.lower()[3:6], sk.upper()[3:6]
            add(qp_s[3:6, :], np.tile(lo, Ks), np.tile(hi, Ks), "pelvis_orientation_support")
            add(fm_s[:3, -1], 0.0, 0.0, "takeoff_zero_grf")
            if soft:  # the force builds up from zero at strike (no impulsive impact, see SolverOptions)
                add(fm_s[:3, 0], 0.0, 0.0, "strike_zero_grf")
            # flight: rotational equations of motion (at the nodes of flight_dynamics_nodes), clearance
            add(fdyn["rot_residual"][:, self.flight_dynamics_nodes()], 0.0, 0.0, "flight_dynamics")
            # (not at take-off, nor at landing: the landing state is the mirrored strike state, whose foot
            # is on the ground by construction; a clearance row there is a dependent active constraint)
            add(fgeo["heights"][:, 1:-1], 0.0, np.inf, "clearance_flight")
            # take-off continuity (C2): joints from the splines, pelvis angles from the support side
            for d in range(3):
                add(S[d][:nj, -1] - Fv[d][3:, 0], 0.0, 0.0, f"takeoff_joint_c{d}")
            add(q_s[3:6, -1] - th_f[:, 0], 0.0, 0.0, "takeoff_pelvis_c0")
            add(qd_s[3:6, -1] - thd_f[:, 0], 0.0, 0.0, "takeoff_pelvis_c1")
            add(qdd_s[3:6, -1] - thdd_f[:, 0], 0.0, 0.0, "takeoff_pelvis_c2")
            # periodic, left/right symmetric end state (end = mirrored start moved one step forward)
            Mi, Ms = sk.mirror_index, sk.mirror_sign
            q0, qd0 = q_s[:, 0], qd_s[:, 0]
            qT = ca.vertcat(p_f[:, -1], th_f[:, -1], qj_f[:, -1])
            qdT = ca.vertcat(pd_f[:, -1], thd_f[:, -1], qdj_f[:, -1])
            shift = np.zeros(self.nq)
            shift[0] = self.timing.step_length_m
            q0m = ca.vertcat(*[Ms[i] * q0[int(Mi[i])] for i in range(self.nq)]) + shift
            qd0m = ca.vertcat(*[Ms[i] * qd0[int(Mi[i])] for i in range(self.nq)])
            add(qT - q0m, 0.0, 0.0, "symmetry_q")
            add(qdT - qd0m, 0.0, 0.0, "symmetry_qd")
            add(q0[0], 0.0, 0.0, "origin")
            if "elbows" in sgeo:
                # the paper's full-body case: at right strike the right elbow is behind the trunk and
                # the left one in front (counter-rotation); fore-aft in the pelvis frame
                amp = 0.10 * self.problem.height_m
                add(sgeo["elbows"][0, 0], -amp - 0.02, -amp + 0.02, "elbow_start_right")
                add(sgeo["elbows"][1, 0], amp - 0.02, amp + 0.02, "elbow_start_left")
            # cost: integral of the active joint torques squared (eq. 23), in (body weight x 1 m)^2,
            # trapezoid on the nodes (each node's cost output is sum(((tau - tau_passive) / W)^2))
            ws, wf = _trapezoid_weights(gr.t_sup), _trapezoid_weights(gr.t_fl)
            J = (ca.mtimes(scost["cost"], ca.DM(ws)) + ca.mtimes(fcost["cost"], ca.DM(wf))) / gr.T
            return J, ca.vertcat(*g)

        o = self.problem.options
        par = ("thread", o.threads) if o.threads > 1 else ("serial",)
        nlp, dopts = build_nodal(X, groups, assemble, par, self._compiled_functions(groups))
        lbx, ubx = self._bounds()
        # lifted variables unbounded: bounds on them were measured to hurt (dependent active bounds
        # through the lifting, Error_In_Step_Computation, and a worse basin from the same guess)
        inf = np.full(a + b + c + d_ + e_, np.inf)
        return (nlp, np.concatenate([lbx, -inf]), np.concatenate([ubx, inf]), np.concatenate(lbg),
                np.concatenate(ubg), names, dopts)

    def flight_dynamics_nodes(self):
        """Flight nodes where the rotational equations of motion (zero net moment about the COM) are
        imposed: by default every flight sample, so that the result obeys the equations of motion at
        every sample it reports (translation is ballistic by construction); ``n_flight_dynamics_nodes``
        spreads fewer evenly (take-off and landing included).

        Measured on paper-normal (14 flight samples, exact Hessian): with 8 flight control points this
        converges in 96 iterations and the fine-grid audit (10x the samples) finds at most 7e-4 BW m
        between the samples; imposing them at 6 nodes only left 0.04-0.06 BW m between nodes; with 16
        control points the spline satisfied the samples and oscillated between them (9 BW m).  (An
        earlier note here blamed rank deficiency for not imposing them everywhere; that was measured
        with a nodal gradient whose structural zeros Ipopt read uninitialized.)"""
        Kf = len(self.grid.t_fl)
        m = self.problem.options.n_flight_dynamics_nodes
        if m is None or m >= Kf:
            return list(range(Kf))
        return sorted(set(np.round(np.linspace(0, Kf - 1, m)).astype(int).tolist()))

    def _elbows(self, q):
        """Fore-aft position of each elbow relative to the pelvis origin, in the pelvis frame (m)."""
        sk = self.sk
        Rs, ps = link_poses(sk, q)
        pel = next(sg for sg in sk.segments if sg.name == "pelvis")
        rel = []
        for side in ("r", "l"):
            l, p = sk.anchors[f"elbow_{side}"]
            e = ps[l] + ca.mtimes(Rs[l], _c(p)) - ps[pel.link]
            rel.append(ca.mtimes(Rs[pel.link].T, e)[0])
        return ca.vertcat(*rel)

    def _passive(self, qj, q_rest=None):
        """Passive joint moments (N m) carried at no cost, so that the cost is on the active part
        ``tau - tau_passive`` while ``tau`` in the result stays the net joint moment:
        * metatarsophalangeal and subtalar joints, both feet, always: ``-k q`` (toe flexors, plantar
          fascia, subtalar ligaments; option ``foot_joint_stiffness_nm_per_rad_per_kg``).  The toes carry
          no ground load in this model and toes and swing foot have tiny inertia, so without it their
          angles are nearly undetermined: the reduced Hessian had eigenvalues ~1e-11 along them, and
          Ipopt's Newton steps ran away (|d| ~ 1e7);
        * in support, if ``q_rest`` (the strike angles) is given: tendon-like springs of the stance knee
          and ankle, ``-k (q - q_rest)`` (option ``stance_spring_nm_per_rad_per_kg``), or, with a strain
          limit ``d`` (options ``stance_spring_limit_knee_deg`` / ``_ankle_deg``), ``-k d tanh((q - q_rest) / d)``:
          the same stiffness at small deflection, a free moment that never exceeds ``k d`` (a tendon in
          series with its muscle stretches only a few per cent; beyond that the muscle, which the cost
          charges, carries the load)."""
        o, sk, m = self.problem.options, self.sk, self.sk.total_mass
        P = [ca.SX(0)] * self.nj
        for nm in ("mtp_angle_r", "mtp_angle_l", "subtalar_angle_r", "subtalar_angle_l"):
            j = sk.index(nm) - 6
            P[j] = -o.foot_joint_stiffness_nm_per_rad_per_kg * m * qj[j]
        if q_rest is not None and o.stance_spring_nm_per_rad_per_kg > 0:
            limits = (o.stance_spring_limit_knee_deg, o.stance_spring_limit_ankle_deg)
            for i, nm in enumerate(STANCE_SPRING_DOFS):
                j = sk.index(nm) - 6
                dq = qj[j] - q_rest[i]
                if limits[i] is not None:
                    d = math.radians(limits[i])
                    dq = d * ca.tanh(dq / d)
                P[j] = P[j] - o.stance_spring_nm_per_rad_per_kg * m * dq
        return ca.vertcat(*P)

    def _accel_regularization(self, qddj):
        """``sqrt(eps) qdd / QDD_REF`` per joint: a small joint-acceleration term in the cost (option
        ``accel_regularization``, common in predictive simulation).  It gives every joint a curvature of
        its own; without it the light distal joints (toes, swing-foot subtalar) left directions with
        reduced-Hessian eigenvalues ~1e-11 along which Ipopt's Newton steps ran away."""
        return math.sqrt(self.problem.options.accel_regularization) * qddj / QDD_REF

    def _compiled_functions(self, groups):
        """The compiled derivative functions of the larger node groups (:mod:`solver.compiled`), per
        ``SolverOptions.compiled``: from the cache, compiled now (``"compile"``), or None (the virtual
        machine).  Sets ``compiled_key`` and ``compiled_used`` (reported in the result's ``solver``)."""
        o = self.problem.options
        mode = "compile" if o.jit else o.compiled
        big = [g for g in groups if g.fn.n_instructions() >= compiled.MIN_INSTRUCTIONS]
        self.compiled_key, self.compiled_used, self.compiled_error = None, False, None
        if mode == "never" or not big:
            return None
        self.compiled_key = key = compiled.cache_key((g.name, g.n_var, g.fn) for g in big)
        names = [f"{g.name}_{s}" for g in big for s in ("jac", "hess")]
        got = compiled.load(key, names)
        if got is None and mode == "compile":
            fns = [f for g in big for f in derivative_functions(g)[1:]]
            try:
                got = compiled.compile_functions(key, fns)
                try:
                    for f in fns:  # the compiled code against CasADi's virtual machine, once per compilation
                        compiled.check(got[f.name()], f)
                except RuntimeError:
                    compiled.discard(key)
                    raise
            except (OSError, RuntimeError) as e:   # no C compiler, a full disk, a mismatch: the VM, said so
                got, self.compiled_error = None, f"{type(e).__name__}: {e}"[:500]
        self.compiled_used = got is not None
        self._compiled = got
        return got

    def node_jacobian(self, name: str) -> ca.Function:
        """The Jacobian of node function ``g_<name>`` with respect to all its inputs but the body's
        numbers (the last), as the NLP uses it:
        compiled when :meth:`build` loaded it from the cache, else an SX Function (built once)."""
        got = (self._compiled or {}).get(f"{name}_jac")
        if got is None:
            if name not in self._node_jac:
                fn = getattr(self, f"g_{name}")
                self._node_jac[name] = derivative_functions(NodeGroup(name, fn, [], fn.n_in() - 1))[1]  # not theta
            got = self._node_jac[name]
        return got

    def _build_nlp_node_functions(self):
        """The NLP's node functions, one small SX function per kind of nonlinearity (see :meth:`build`).

        The pelvis motion (support: from the rolling stance foot through the inverted stance leg;
        flight: the ballistic COM minus the body's COM offset), the actuated joint torques and the
        stance foot's ground wrench are *lifted*: node variables tied to these functions by
        equalities, so that no node function composes more than one stage.  Measured on lower26
        (paper-normal), the exact Lagrangian Hessian of one support node took 1.74 M SX instructions
        with the stages composed (the inverse dynamics of a pelvis pose that is itself a second-order
        function of the stance leg, the contact rules products of its outputs); split like this the
        same node needs about 0.25 M, the inverse dynamics' own Hessian (0.2 M) being most of it.

        support (per node, K_s nodes)
            ``sup_kin``  (qj, qdj, qddj, alpha, prm)          -> pelvis q, qd, qdd       (= lifted)
            ``sup_dyn``  (pelvis q, qd, qdd, qj, qdj, qddj)   -> tau / W, F / W, M / W  (= lifted)
            ``sup_con``  (F / W, M / W, alpha, prm)           -> contact inequalities
            ``sup_geo``  (pelvis q, qd, qj, qdj)              -> foot-point heights, COM, COM rate
            ``sup_cost`` (tau / W, qj, qddj, q_rest)          -> the node's cost
        flight (per node, K_f nodes)
            ``fl_kin``   (th, thd, thdd, qj, qdj, qddj, c_to, v_to, t) -> pelvis translation and rates
            ``fl_dyn``   (pelvis p, pd, pdd, th, thd, thdd, qj, qdj, qddj) -> tau / W, rotational residual
            ``fl_geo``   (pelvis p, th, qj)                   -> foot-point heights
            ``fl_cost``  (tau / W, qj, qddj)                  -> the node's cost
        Node cost: ``sum((tau / W - tau_passive / W)^2) + eps sum((qdd / QDD_REF)^2)``."""
        sk, nj, W = self.sk, self.nj, self.weight
        Fn = ca.Function
        # ---- support
        th_in, th_nm = self._theta_input()
        f = self.f_sup
        ins = f.sx_in()                       # qj, qdj, qddj, alpha (3), prm, theta
        o = dict(zip(f.name_out(), f.call(ins)))
        self.g_sup_kin = Fn("sup_kin", ins, [o["q"][:6], o["qd"][:6], o["qdd"][:6]],
                            f.name_in(), ["q_pel", "qd_pel", "qdd_pel"])
        qj, qdj, qddj, a3, prm = ins[:5]
        qp, qdp, qddp = ca.SX.sym("q_pel", 6), ca.SX.sym("qd_pel", 6), ca.SX.sym("qdd_pel", 6)
        q, qd, qdd = ca.vertcat(qp, qj), ca.vertcat(qdp, qdj), ca.vertcat(qddp, qddj)
        tau, F, M = inverse_dynamics(sk, q, qd, qdd, contact_link=self.foot_r.link)
        self.g_sup_dyn = Fn("sup_dyn", [qp, qdp, qddp, qj, qdj, qddj, *th_in], [tau[6:] / W, ca.vertcat(F, M) / W],
                            ["q_pel", "qd_pel", "qdd_pel", "qj", "qdj", "qddj", *th_nm], ["tau", "fm"])
        fm = ca.SX.sym("fm", 6)
        self.g_sup_con = Fn("sup_con", [fm, a3, prm, *th_in], [self._contact_rules(fm[:3], fm[3:], a3[0], prm)],
                            ["fm", "alpha", "prm", *th_nm], ["g_contact"])
        com = center_of_mass(sk, q)
        geo_names = ["heights", "com", "com_d"]
        geo = [self._heights(q, self.points_sup), com, ca.mtimes(ca.jacobian(com, q), qd)]
        if self._arm_swing:
            geo_names.append("elbows")
            geo.append(self._elbows(q))
        self.g_sup_geo = Fn("sup_geo", [qp, qdp, qj, qdj, *th_in], geo, ["q_pel", "qd_pel", "qj", "qdj", *th_nm],
                            geo_names)
        # ---- flight
        f = self.f_fl
        ins = f.sx_in()                       # th, thd, thdd, qj, qdj, qddj, c_to, v_to, tt, theta
        o = dict(zip(f.name_out(), f.call(ins)))
        self.g_fl_kin = Fn("fl_kin", ins, [o["q"][:3], o["qd"][:3], o["qdd"][:3]], f.name_in(), ["p", "pd", "pdd"])
        th, thd, thdd, qj, qdj, qddj = ins[:6]
        p, pd, pdd = ca.SX.sym("p", 3), ca.SX.sym("pd", 3), ca.SX.sym("pdd", 3)
        qf, qdf, qddf = ca.vertcat(p, th, qj), ca.vertcat(pd, thd, qdj), ca.vertcat(pdd, thdd, qddj)
        tau_f = inverse_dynamics(sk, qf, qdf, qddf)[0]
        self.g_fl_dyn = Fn("fl_dyn", [p, pd, pdd, th, thd, thdd, qj, qdj, qddj, *th_in],
                           [tau_f[6:] / W, tau_f[3:6] / W],
                           ["p", "pd", "pdd", "th", "thd", "thdd", "qj", "qdj", "qddj", *th_nm], ["tau", "rot_residual"])
        self.g_fl_geo = Fn("fl_geo", [p, th, qj, *th_in], [self._heights(qf, self.points_fl)],
                           ["p", "th", "qj", *th_nm], ["heights"])
        self._build_cost_functions(th_in, th_nm)

    def _build_cost_functions(self, th_in, th_nm):
        """The node cost functions ``sup_cost`` / ``fl_cost`` and their residuals (see
        :meth:`_build_nlp_node_functions`); the only node functions that read :attr:`COST_OPTIONS`."""
        nj, W, Fn = self.nj, self.weight, ca.Function
        tw, qj, qddj = ca.SX.sym("tau", nj), ca.SX.sym("qj", nj), ca.SX.sym("qddj", nj)
        q_rest = ca.SX.sym("q_rest", len(STANCE_SPRING_DOFS))
        r = ca.vertcat(tw - self._passive(qj, q_rest) / W, self._accel_regularization(qddj))
        self.g_sup_cost = Fn("sup_cost", [tw, qj, qddj, q_rest, *th_in], [ca.sumsqr(r)],
                             ["tau", "qj", "qddj", "q_rest", *th_nm], ["cost"])
        self.r_sup_cost = Fn("sup_residual", [tw, qj, qddj, q_rest, *th_in], [r])
        r = ca.vertcat(tw - self._passive(qj) / W, self._accel_regularization(qddj))
        self.g_fl_cost = Fn("fl_cost", [tw, qj, qddj, *th_in], [ca.sumsqr(r)], ["tau", "qj", "qddj", *th_nm], ["cost"])
        self.r_fl_cost = Fn("fl_residual", [tw, qj, qddj, *th_in], [r])

    def q_bounds(self):
        """``(lower, upper)`` of every DOF's q as this problem imposes them (rad, m): the skeleton's limits
        (goniometry; the pelvis orientation's modelling bounds), the elbows narrowed to the running arm
        posture in the paper's full-body case."""
        sk = self.sk
        lo, hi = sk.lower(), sk.upper()
        if self._arm_swing:
            # the running arm posture (SolverOptions.running_elbow_flexion_deg)
            e_lo, e_hi = np.radians(self.problem.options.running_elbow_flexion_deg)
            for side in ("r", "l"):
                i = sk.index(f"elbow_flex_{side}")
                lo[i], hi[i] = max(lo[i], e_lo), min(hi[i], e_hi)
        return lo, hi

    def _bounds(self):
        nj = self.nj
        lo, hi = self.q_bounds()
        lbs = np.tile(np.append(lo[6:], ALPHA_BOUNDS[0])[:, None], (1, self.ns))
        ubs = np.tile(np.append(hi[6:], ALPHA_BOUNDS[1])[:, None], (1, self.ns))
        lbf = np.tile(lo[3:][:, None], (1, self.nf))
        ubf = np.tile(hi[3:][:, None], (1, self.nf))
        H = self.problem.height_m
        lbp = np.array([-2.0, 0.0, -0.35])
        ubp = np.array([2.0, 0.25 * H, 0.35])
        return self.pack(lbs, lbf, lbp), self.pack(ubs, ubf, ubp)

    # ---------------------------------------------------------------------------------------------
    def initial_guess(self) -> np.ndarray:
        """A running-like guess: sagittal joint patterns after Novacheck (1998), both legs half a
        stride apart (so the guess is already left/right symmetric), upright trunk."""
        sk, nj, gr = self.sk, self.nj, self.grid
        beta = gr.t_s / (2 * gr.T)      # stance fraction of the stride

        def bump(p, c, w):
            d = (p - c + 0.5) % 1.0 - 0.5
            return np.exp(-(d / w) ** 2)

        def pattern(p):
            hip = 12.5 + 22.5 * np.cos(2 * np.pi * (p - 0.85))
            knee = 12 + 25 * bump(p, 0.5 * beta, beta / 3) + 80 * bump(p, beta + 0.4 * (1 - beta), 0.15)
            ankle = 3 + 12 * bump(p, 0.5 * beta, beta / 3) - 22 * bump(p, beta, 0.08)
            return np.radians(hip), np.radians(knee), np.radians(ankle)

        names = sk.dof_names
        ts = np.linspace(0, gr.t_s, 40)
        tf = np.linspace(gr.t_s, gr.T, 40)

        def joints(t):
            Q = np.zeros((len(t), nj))
            for side, off in (("r", 0.0), ("l", 0.5)):
                h, k, a = pattern(t / (2 * gr.T) + off)
                Q[:, names.index(f"hip_flexion_{side}") - 6] = h
                Q[:, names.index(f"knee_angle_{side}") - 6] = k
                Q[:, names.index(f"ankle_angle_{side}") - 6] = a
            if "elbow_flex_r" in names:
                for side in ("r", "l"):
                    Q[:, names.index(f"elbow_flex_{side}") - 6] = math.radians(80)
            return Q

        Qs, Qf = joints(ts), joints(tf)
        h, k, a = pattern(ts / (2 * gr.T))
        alpha = np.clip(h - k + a, ALPHA_BOUNDS[0] + 0.05, ALPHA_BOUNDS[1] - 0.05)
        Ps = bspline.fit_control_points(self.knots_s, ts / gr.t_s, np.column_stack([Qs, alpha])).T
        lbx, ubx = self._bounds()
        z0 = A_HIP * self.problem.height_m
        Pf0 = np.zeros((3 + nj, self.nf))
        x0 = np.clip(self.pack(Ps, Pf0, [0.0, z0, 0.0]), lbx, ubx)
        sup, _, to = self.evaluate(ca.DM(x0))
        x0[len(x0) - 3] = -float(sup["q"][0, 0])          # foot placed so that the pelvis starts at x = 0
        Ps = np.array(self.unpack(ca.DM(x0))[0])
        # support phase adjusted so that the pelvis moves like the COM of an ideal run (solver.guess)
        Ps, prm = fit_support(self, Ps, np.array(self.unpack(ca.DM(x0))[2]).ravel())
        # strictly inside the bounds (Ipopt would push a point on a bound inwards and so break the
        # lifting equalities of the start point)
        margin = 1e-3 * (ubx - lbx)
        x0 = np.clip(self.pack(Ps, Pf0, prm), lbx + margin, ubx - margin)
        sup, _, to = self.evaluate(ca.DM(x0))
        x0[len(x0) - 3] -= float(sup["q"][0, 0])          # pelvis exactly at x = 0 at strike
        Ps = np.array(self.unpack(ca.DM(x0))[0])
        sup, _, to = self.evaluate(ca.DM(x0))
        # flight splines: least squares on the patterns, with C2 take-off continuity and the symmetric
        # end state (q, qd) imposed exactly, so the guess already satisfies the linear conditions
        q0, qd0 = np.array(sup["q"])[:, 0], np.array(sup["qd"])[:, 0]
        shift = np.zeros(self.nq)
        shift[0] = self.timing.step_length_m
        qT, qdT = sk.mirror(q0) + shift, sk.mirror(qd0)
        start = [np.array(to[k]).ravel()[3:] for k in ("q", "qd", "qdd")]
        B = [bspline.basis_matrix(self.knots_f, [0.0], d)[0] / gr.t_f ** d for d in range(3)]
        Bend = [bspline.basis_matrix(self.knots_f, [1.0], d)[0] / gr.t_f ** d for d in range(2)]
        rows = np.array(B + Bend)
        targets = np.array(start + [qT[3:], qdT[3:]])
        vals = np.column_stack([np.linspace(start[0][:3], qT[3:6], len(tf)), Qf])
        Pf = bspline.fit_constrained(self.knots_f, (tf - gr.t_s) / gr.t_f, vals, rows, targets,
                                     accel_weight=1.0).T
        x0 = np.clip(self.pack(Ps, Pf, np.array(self.unpack(ca.DM(x0))[2]).ravel()), lbx + margin, ubx - margin)
        return x0
