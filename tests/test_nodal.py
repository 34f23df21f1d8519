"""The node-by-node derivatives (solver.nodal) equal CasADi's own automatic derivatives of the same NLP."""
import casadi as ca
import numpy as np
import pytest

from solver.nodal import NodeGroup, build_nodal
from solver.ocp import Transcription
from solver.problem import RunningProblem, SolverOptions


def _reference(nlp):
    X = nlp["x"]
    lam, sig = ca.MX.sym("lam", nlp["g"].numel()), ca.MX.sym("sig")
    jac = ca.Function("ref_jac", [X], [ca.jacobian(nlp["g"], X)])
    grad = ca.Function("ref_grad", [X], [ca.gradient(nlp["f"], X)])
    hess = ca.Function("ref_hess", [X, sig, lam], [ca.triu(ca.hessian(sig * nlp["f"] + ca.dot(lam, nlp["g"]), X)[0])])
    return jac, grad, hess


def _check(nlp, d, x, rng):
    jac, grad, hess = _reference(nlp)
    lam = rng.standard_normal(nlp["g"].numel())
    sig = 0.7
    J_ref, J = np.array(jac(x).full()), np.array(d["jac_g"](x, [])[1].full())
    assert np.max(np.abs(J - J_ref)) <= 1e-12 * max(1.0, np.max(np.abs(J_ref)))
    g_ref, g = np.array(grad(x).full()), np.array(d["grad_f"](x, [])[1].full())
    assert np.max(np.abs(g - g_ref)) <= 1e-12 * max(1.0, np.max(np.abs(g_ref)))
    H_ref, H = np.array(hess(x, sig, lam).full()), np.array(d["hess_lag"](x, [], sig, lam).full())
    assert np.max(np.abs(H - H_ref)) <= 1e-11 * max(1.0, np.max(np.abs(H_ref)))
    # the value functions agree with the NLP's own f and g
    fg = ca.Function("fg", [nlp["x"]], [nlp["f"], nlp["g"]])
    f0, g0 = fg(x)
    assert float(d["grad_f"](x, [])[0]) == pytest.approx(float(f0), rel=1e-14, abs=1e-14)
    assert np.allclose(np.array(d["jac_g"](x, [])[0]), np.array(g0), rtol=1e-14, atol=1e-14)


def _toy():
    """A chain of nonlinear nodes with a shared parameter (not in the cost), a constant input and
    cross-node couplings."""
    K = 7
    x = ca.MX.sym("x", 2 * K + 1)
    u, s = ca.SX.sym("u", 2), ca.SX.sym("s")
    t = ca.SX.sym("t")
    fn = ca.Function("node", [u, s, t], [ca.vertcat(ca.sin(u[0] * u[1]) + s * t, ca.exp(0.3 * u[0]) * s ** 2),
                                          (u[0] - 1) ** 2 + 10 * (u[1] - u[0] ** 2) ** 2],
                     ["u", "s", "t"], ["y", "cost"])
    U = ca.reshape(x[:2 * K], 2, K) * ca.DM([[1.0], [2.0]])
    grp = NodeGroup("g", fn, [U, ca.repmat(x[2 * K], 1, K), ca.DM(np.linspace(0, 1, K)).T], 2)

    def assemble(X, outs):
        o = outs[0]
        g = ca.vertcat(ca.vec(o["y"][:, 1:] - o["y"][:, :-1]), X[0] + X[-1], o["y"][0, 0] - 3 * X[3])
        return ca.sum2(o["cost"]) + 2 * X[1], g
    return build_nodal(x, [grp], assemble)


def test_toy_nodal_nlp_matches_casadi():
    """A chain of nonlinear nodes with a shared parameter, a constant input and cross-node couplings."""
    rng = np.random.default_rng(3)
    nlp, d = _toy()
    _check(nlp, d, rng.standard_normal(nlp["x"].numel()), rng)


def test_ipopt_iterates_with_nodal_derivatives_equal_casadis_and_repeat():
    """Through nlpsol/Ipopt, not only by direct calls: the objective's gradient has structural zeros
    here (the shared parameter is not in the cost).  A sparse grad_f output once left those entries
    of Ipopt's dense gradient uninitialized, so two identical solves took different paths."""
    nlp, d = _toy()
    assert d["grad_f"].sparsity_out(1).is_dense()
    x0 = np.linspace(-0.5, 0.5, nlp["x"].numel())

    def run(nodal):
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 8}
        if nodal:
            opts.update({k: d[k] for k in ("grad_f", "jac_g", "hess_lag")})
        S = ca.nlpsol("toy", "ipopt", nlp, opts)
        S(x0=x0, lbg=0, ubg=0)
        it = S.stats()["iterations"]
        return np.array(it["obj"]), np.array(it["inf_du"])

    ref = run(False)
    for _ in range(3):
        got = run(True)
        assert np.allclose(got[0], ref[0], rtol=1e-9, atol=1e-12)
        assert np.allclose(got[1], ref[1], rtol=1e-6, atol=1e-12)


def test_nodal_rejects_nonlinear_assembly():
    x = ca.MX.sym("x", 3)
    u = ca.SX.sym("u")
    fn = ca.Function("node", [u], [u ** 2], ["u"], ["y"])
    grp = NodeGroup("g", fn, [x.T], 1)
    with pytest.raises(ValueError, match="not linear"):
        build_nodal(x, [grp], lambda X, o: (ca.sum2(o[0]["y"] ** 2), X))


@pytest.mark.parametrize("spring", [0.0, 5.0])
def test_running_nlp_derivatives_match_casadi(spring):
    """The running step's NLP (coarse grid, with and without stance springs): the nodal Jacobian,
    gradient and Lagrangian Hessian equal CasADi's at a perturbed initial guess with random multipliers."""
    opts = SolverOptions(n_ctrl_support=6, n_ctrl_flight=6, n_support_nodes=8,
                         stance_spring_nm_per_rad_per_kg=spring)
    tr = Transcription(RunningProblem.preset("paper-normal", options=opts))
    nlp, lbx, ubx, lbg, ubg, names, d = tr.build()
    rng = np.random.default_rng(0)
    x = tr.lift(tr.initial_guess())
    _check(nlp, d, x + 0.01 * rng.standard_normal(len(x)), rng)
