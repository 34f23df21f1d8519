"""A dynamically plausible support phase for the initial guess.

Joint patterns alone (Novacheck 1998, :meth:`solver.ocp.Transcription.initial_guess`) put the
stance-rooted pelvis on a trajectory whose accelerations imply a vertical ground force that goes
negative in early stance and peaks late (pendular vaulting): a guess from which Ipopt tends to stall
in a poor basin (measured: cost 4-6 (body weight x m)^2 against ~0.02 reached from a better path).
Here the support-phase control points are adjusted, by least squares on the stance-rooted kinematics
only (no dynamics), so that the pelvis follows the centre-of-mass motion of an ideal run at the
problem's speed and timing:

* vertical force a half-sine over support, ``F(t) = A sin(pi t / t_s)``, with ``A`` fixed by the vertical
  impulse over the step (``A t_s 2/pi = m g T``); the COM then leaves the ground with vertical velocity
  ``+g t_f / 2``, lands with ``-g t_f / 2``, and is at the same height at strike and take-off;
* constant forward speed; pelvis angles near zero;
* the joint patterns as a weak prior.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy import sparse as _sparse
from scipy.optimize import least_squares

from . import stopping

G = 9.81


def _csc(m: ca.DM):
    """A CasADi sparse matrix as a SciPy CSC matrix."""
    sp = m.sparsity()
    return _sparse.csc_matrix((np.array(m.nonzeros()), np.array(sp.row()), np.array(sp.colind())),
                              shape=(m.size1(), m.size2()))


def vertical_profile(t, t_s, t_f):
    """Vertical COM displacement, velocity and acceleration (m, m/s, m/s^2) in support, from strike."""
    T = t_s + t_f
    A = G * T / t_s * np.pi / 2
    w = np.pi / t_s
    v0 = -G * t_f / 2
    acc = A * np.sin(w * t) - G
    vel = v0 + A / w * (1 - np.cos(w * t)) - G * t
    pos = v0 * t + A / w * (t - np.sin(w * t) / w) - G * t ** 2 / 2
    return pos, vel, acc


def fit_support(tr, Ps0: np.ndarray, prm0: np.ndarray, max_nfev: int = 25):
    """Returns ``(Ps, prm)``: support control points and foot placement whose stance-rooted pelvis
    follows the ideal-run COM motion (see the module docstring)."""
    gr, nj = tr.grid, tr.nj
    t = gr.t_sup
    Ks = len(t)
    v = tr.problem.speed_mps
    y, yd, ydd = vertical_profile(t, gr.t_s, gr.t_f)
    n_ps = Ps0.size
    # prior: sagittal patterns loosely (0.15 rad), the other joints close to neutral (0.03 rad)
    sagittal = ("hip_flexion", "knee_angle", "ankle_angle", "mtp_angle", "lumbar_extension",
                "thoracic_extension", "elbow_flex", "shoulder_flex")
    names = list(tr.sk.dof_names[6:]) + ["alpha"]
    prior_sd = np.array([0.15 if n.startswith(sagittal) or n == "alpha" else 0.03 for n in names])
    # the residual is linear in X and in the stance-leg kinematics' outputs y_k at the nodes, whose inputs
    # u_k are linear in X: r = A_x X + A_y y(u) + r_0, dr/dX = A_x + A_y blockdiag(dy_k/du_k) P, with
    # dy_k/du_k from the node Jacobian the NLP uses (compiled when cached: solver.compiled)
    X = ca.MX.sym("X", n_ps + 2)
    Ps = ca.reshape(X[:n_ps], Ps0.shape[0], Ps0.shape[1])
    prm = ca.vertcat(X[n_ps], prm0[1], prm0[2])
    S, _ = tr.phase_values(Ps, ca.DM.zeros(3 + nj, tr.nf))
    U = ca.vertcat(S[0][:nj, :], S[1][:nj, :], S[2][:nj, :], S[0][nj, :], S[1][nj, :], S[2][nj, :],
                   ca.repmat(prm, 1, Ks))
    sizes = [tr.g_sup_kin.size_in(i)[0] for i in range(tr.g_sup_kin.n_in() - 1)]   # the last: theta
    Y = ca.MX.sym("Y", 18, Ks)                    # pelvis q, qd, qdd at the nodes
    q, qd, qdd = Y[0:6, :], Y[6:12, :], ca.vertcat(Y[12:18, :], S[2][:nj, :])
    res = [
        (q[0, :] - ca.DM(v * t).T) / 0.01,
        (q[1, :] - X[n_ps + 1] - ca.DM(y).T) / 0.01,
        (qd[0, :] - v) / 0.1,
        (qd[1, :] - ca.DM(yd).T) / 0.1,
        qdd[0, :] / 2.0,
        (qdd[1, :] - ca.DM(ydd).T) / 2.0,
        q[3:6, :] / 0.05,
        qd[3:6, :] / 1.0,
        qdd[3:6, :] / 20.0,
        qdd[6:, :] / 60.0,                        # smooth joints (rad/s^2), no spikes at take-off
        (X[:n_ps] - Ps0.ravel(order="F")) / ca.DM(np.tile(prior_sd, Ps0.shape[1])),
    ]
    r = ca.vertcat(*[ca.vec(e) for e in res])
    Yv = ca.vec(Y)
    lin = ca.Function("lin", [X, Yv], [ca.jacobian(r, X), ca.jacobian(r, Yv), ca.jacobian(ca.vec(U), X)])
    z = ca.DM.zeros(X.numel())
    A_x, A_y, P = (ca.sparsify(m) for m in lin(z, ca.DM.zeros(Yv.numel())))
    r0 = np.array(ca.Function("r0", [X, Yv], [r])(z, 0)).ravel()
    u0 = np.array(ca.Function("u0", [X], [ca.vec(U)])(z)).ravel()
    Ax, Ay, Pm = (_csc(m) for m in (A_x, A_y, P))
    f_y = tr.g_sup_kin.map(Ks)
    f_j = tr.node_jacobian("sup_kin").map(Ks)
    nu = sum(sizes)
    const = tr.node_constants(Ks)

    def inputs(x):
        Um = (Pm @ x + u0).reshape(nu, Ks, order="F")
        split = np.cumsum([0] + sizes)
        return [Um[split[i]:split[i + 1], :] for i in range(len(sizes))] + const

    def Fr(x):
        yk = f_y(*inputs(x))
        yv = np.vstack([np.array(a) for a in yk]).ravel(order="F")
        return Ax @ x + Ay @ yv + r0

    def Fj(x):
        Jk = np.array(f_j(*inputs(x)))            # (18, nu * Ks)
        BD = _sparse.block_diag([Jk[:, k * nu:(k + 1) * nu] for k in range(Ks)], format="csc")
        return (Ax + Ay @ BD @ Pm).toarray()

    lbx, ubx = tr._bounds()
    a = n_ps
    lb = np.concatenate([lbx[:a], [lbx[-3]], [-1.0]])
    ub = np.concatenate([ubx[:a], [ubx[-3]], [2.0]])
    x0 = np.concatenate([Ps0.ravel(order="F"), [prm0[0]], [0.0]])
    qy = np.array(f_y(*inputs(x0))[0])[1, :]
    x0[-1] = float(np.mean(qy - y))
    x0 = np.clip(x0, lb + 1e-9, ub - 1e-9)

    def fun(x):
        stopping.check()
        return Fr(x)

    def jac(x):
        stopping.check()
        return Fj(x)

    stopping.check()

    sol = least_squares(fun, x0, jac=jac, bounds=(lb, ub), method="trf", max_nfev=max_nfev, x_scale="jac")
    x = sol.x
    return x[:n_ps].reshape(Ps0.shape, order="F"), np.array([x[n_ps], prm0[1], prm0[2]])
