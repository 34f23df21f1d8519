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

import contextlib
import contextvars
from typing import Callable, Iterator, Optional

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

G = 9.81

# ``solver.solve.solve(should_stop=...)`` puts its check here around the initial guess, so that the fit
# (the longest build stage: tens of seconds on the full model) can be stopped without a parameter threaded
# through :meth:`solver.ocp.Transcription.initial_guess`.
_should_stop: contextvars.ContextVar[Optional[Callable[[], bool]]] = contextvars.ContextVar("should_stop",
                                                                                           default=None)


class Stopped(Exception):
    """Raised out of :func:`fit_support` when the check installed by :func:`stop_when` returns True."""


@contextlib.contextmanager
def stop_when(should_stop: Optional[Callable[[], bool]]) -> Iterator[None]:
    """Within the block, :func:`fit_support` asks ``should_stop()`` at every residual and Jacobian
    evaluation and raises :class:`Stopped` once it returns True."""
    token = _should_stop.set(should_stop)
    try:
        yield
    finally:
        _should_stop.reset(token)


def _check_stop() -> None:
    fn = _should_stop.get()
    if fn is not None and fn():
        raise Stopped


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
    X = ca.SX.sym("X", n_ps + 2)                  # Ps, u_ref, pelvis height offset (SX: a small, fast fit)
    Ps = ca.reshape(X[:n_ps], Ps0.shape[0], Ps0.shape[1])
    prm = ca.vertcat(X[n_ps], prm0[1], prm0[2])
    S, _ = tr.phase_values(Ps, ca.DM.zeros(3 + nj, tr.nf))
    # the pelvis motion only (the stance-leg kinematics, not the inverse dynamics)
    out = tr.g_sup_kin.map(Ks)(S[0][:nj, :], S[1][:nj, :], S[2][:nj, :],
                               ca.vertcat(S[0][nj, :], S[1][nj, :], S[2][nj, :]), ca.repmat(prm, 1, Ks))
    q, qd, qdd = out[0], out[1], ca.vertcat(out[2], S[2][:nj, :])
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
    Fr = ca.Function("guess_fit", [X], [r])
    Fj = ca.Function("guess_fit_jac", [X], [ca.jacobian(r, X)])
    lbx, ubx = tr._bounds()
    a = n_ps
    lb = np.concatenate([lbx[:a], [lbx[-3]], [-1.0]])
    ub = np.concatenate([ubx[:a], [ubx[-3]], [2.0]])
    x0 = np.concatenate([Ps0.ravel(order="F"), [prm0[0]], [0.0]])
    qy = np.array(ca.Function("qy", [X], [q[1, :]])(x0)).ravel()
    x0[-1] = float(np.mean(qy - y))
    x0 = np.clip(x0, lb + 1e-9, ub - 1e-9)

    def fun(x):
        _check_stop()
        return np.array(Fr(x)).ravel()

    def jac(x):
        _check_stop()
        return np.array(Fj(x))

    _check_stop()

    sol = least_squares(fun, x0, jac=jac, bounds=(lb, ub), method="trf", max_nfev=max_nfev, x_scale="jac")
    x = sol.x
    return x[:n_ps].reshape(Ps0.shape, order="F"), np.array([x[n_ps], prm0[1], prm0[2]])
