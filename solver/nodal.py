"""Exact derivatives of a *nodal* NLP, assembled from small per-node derivative functions.

An NLP is nodal when every nonlinearity sits in a node function evaluated independently at each node:

    u_k = P_k x + c_k                 (node inputs: linear in the NLP variables x)
    y_k = phi(u_k)                    (one SX node function per group, the same at every node of the group)
    f   = c_x^T x + sum_k c_k^T y_k   (objective: linear in x and the node outputs)
    g   = A_x x + sum_k A_k y_k + b   (constraints: linear in x and the node outputs)

Then, with J_k = d phi / d u (u_k) and mu_k = A_k^T lam_g + lam_f c_k,

    grad f  = c_x + sum_k P_k^T J_k^T c_k
    jac g   = A_x + sum_k A_k J_k P_k
    hess L  = sum_k P_k^T  hess_u (mu_k^T phi)(u_k)  P_k          (L = lam_f f + lam_g^T g)

Each node's Jacobian and Lagrangian Hessian are symbolic SX functions of that node alone (a few tens
of inputs), mapped over the nodes; the constant sparse matrices P, A and c are read off the linear
assembly once.  CasADi's automatic Hessian of the same NLP colours the whole Lagrangian and runs one
forward-over-reverse sweep of every node function per colour through its MX virtual machine; this is
the same exact Hessian (``tests/test_nodal.py`` checks it against CasADi's) at a fraction of the cost.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import casadi as ca
import numpy as np

from . import stopping

__all__ = ["NodeGroup", "build_nodal", "derivative_functions"]


@dataclass
class NodeGroup:
    """``fn`` (an SX Function with column-vector inputs/outputs) evaluated at ``K`` nodes.

    ``args[i]`` is the i-th input over the nodes (size_in(i)[0] x K): an MX expression linear in x for
    the first ``n_var`` inputs, a numeric matrix for the rest (constants such as node times)."""
    name: str
    fn: ca.Function
    args: Sequence
    n_var: int
    residual: ca.Function | None = None   # r(inputs) with the node's "cost" output == sum(r^2)

    @property
    def K(self):
        return int(self.args[0].shape[1])


def _constant(expr, syms, what):
    if any(ca.depends_on(expr, s) for s in syms):
        raise ValueError(f"nodal NLP: {what} is not linear")
    return ca.Function("c", syms, [expr])(*[ca.DM.zeros(s.sparsity()) for s in syms])


def _blockdiag(M, ncol):
    return ca.diagcat(*ca.horzsplit(M, ncol))


def _stacked(gr: NodeGroup):
    u = gr.fn.sx_in()
    return u, ca.vertcat(*[ca.vec(o) for o in gr.fn.call(u)])


def value_function(gr: NodeGroup) -> ca.Function:
    """The group's node function with its outputs stacked (``<name>_y``)."""
    u, y = _stacked(gr)
    return ca.Function(f"{gr.name}_y", u, [y])


def derivative_functions(gr: NodeGroup) -> tuple[ca.Function, ca.Function, ca.Function]:
    """:func:`value_function`, the Jacobian with respect to the variable inputs (``<name>_jac``) and the
    Hessian of ``mu^T y`` with respect to them (``<name>_hess``, the multipliers ``mu`` an extra last
    input): SX Functions of one node."""
    u, y = _stacked(gr)
    uvar = ca.vertcat(*[ca.vec(v) for v in u[:gr.n_var]])
    mu = ca.SX.sym("mu", y.numel())
    return (ca.Function(f"{gr.name}_y", u, [y]),
            ca.Function(f"{gr.name}_jac", u, [ca.jacobian(y, uvar)]),
            ca.Function(f"{gr.name}_hess", [*u, mu], [ca.hessian(ca.dot(mu, y), uvar)[0]]))


def build_nodal(x: ca.MX, groups: Sequence[NodeGroup],
                assemble: Callable[[ca.MX, list], tuple], parallel: tuple = ("serial",),
                compiled: dict | None = None):
    """Returns ``(nlp, options)`` for ``ca.nlpsol``: ``nlp = {x, f, g}`` and the options
    ``grad_f``, ``jac_g``, ``hess_lag`` computed node by node.

    ``assemble(x, outputs)`` gets, per group, a dict output-name -> (n x K) symbol and returns
    ``(f, g)``, both linear in x and in the outputs (checked).  ``compiled`` (name -> Function, e.g.
    :func:`solver.compiled.load`) gives a group's ``<name>_jac`` and ``<name>_hess`` (both, or they are
    not used): that group is then not differentiated symbolically at all."""
    compiled = compiled or {}
    node = []
    for gr in groups:
        fn = gr.fn
        # the node function itself stays in the virtual machine (CasADi differentiates it through the
        # NLP expression, e.g. for the bound multipliers after a solve); its derivatives may be compiled
        if f"{gr.name}_jac" in compiled and f"{gr.name}_hess" in compiled:
            F, FJ, FH = value_function(gr), compiled[f"{gr.name}_jac"], compiled[f"{gr.name}_hess"]
        else:
            F, FJ, FH = derivative_functions(gr)
            stopping.check()   # a solve's should_stop, between the groups' symbolic derivatives (solver.stopping)
        u = fn.sx_in()
        nu = sum(fn.size_in(i)[0] * fn.size_in(i)[1] for i in range(gr.n_var))
        ny = sum(fn.size_out(i)[0] * fn.size_out(i)[1] for i in range(fn.n_out()))
        Uvar = ca.vertcat(*gr.args[:gr.n_var])
        P = _constant(ca.jacobian(ca.vec(Uvar), x), [x], f"input map of {gr.name}")
        Ysym = ca.MX.sym(f"Y_{gr.name}", ny, gr.K)
        names, rows, r = fn.name_out(), {}, 0
        for i, nm in enumerate(names):
            n = fn.size_out(i)[0] * fn.size_out(i)[1]
            rows[nm] = Ysym[r:r + n, :]
            r += n
        FGN = None
        if gr.residual is not None:
            uvar = ca.vertcat(*[ca.vec(v) for v in u[:gr.n_var]])
            Jr = ca.jacobian(gr.residual.call(u)[0], uvar)
            FGN = ca.Function(f"{gr.name}_gn", u, [2 * ca.mtimes(Jr.T, Jr)])
            off = 0
            for i, nm in enumerate(names):
                if nm == "cost":
                    break
                off += fn.size_out(i)[0] * fn.size_out(i)[1]
        node.append(dict(gr=gr, F=F, FJ=FJ, FH=FH, FGN=FGN, P=ca.sparsify(P), nu=nu, ny=ny, Ysym=Ysym,
                         rows=rows, cost_row=off if FGN is not None else None))

    f_lin, g_lin = assemble(x, [nd["rows"] for nd in node])
    syms = [x] + [nd["Ysym"] for nd in node]
    A_x = ca.sparsify(_constant(ca.jacobian(g_lin, x), syms, "constraint assembly"))
    c_x = ca.sparsify(_constant(ca.gradient(f_lin, x), syms, "objective assembly"))
    for nd in node:
        Yv = ca.vec(nd["Ysym"])
        nd["A"] = ca.sparsify(_constant(ca.jacobian(g_lin, Yv), syms, "constraint assembly"))
        nd["c"] = ca.sparsify(_constant(ca.gradient(f_lin, Yv), syms, "objective assembly"))
    L = ca.Function("assemble", syms, [g_lin])

    def mapped(fun, nd, *extra):
        gr = nd["gr"]
        return fun.map(gr.K, *parallel)(*gr.args, *extra)

    Y = [mapped(nd["F"], nd) for nd in node]
    g = L(x, *Y)
    # the objective from its linear form, so that it reads only the groups it depends on (the cost
    # nodes): Ipopt evaluates f as often as g, and through the assembly above each evaluation of f ran
    # every node function (3.7 ms per evaluation for paper-backpack, as much as g)
    f = ca.Function("objective_constant", syms, [f_lin])(*[ca.DM.zeros(s_.sparsity()) for s_ in syms])
    f = f + ca.dot(ca.MX(c_x), x)
    for nd, Yk in zip(node, Y):
        if nd["c"].nnz():
            f = f + ca.dot(ca.MX(nd["c"]), ca.vec(Yk))
    nlp = {"x": x, "f": f, "g": g}

    p = ca.MX.sym("p", 0)
    jac = ca.MX(A_x)
    grad = ca.MX(c_x)
    for nd in node:
        BD = _blockdiag(mapped(nd["FJ"], nd), nd["nu"])
        JP = ca.mtimes(BD, nd["P"])
        jac = jac + ca.mtimes(nd["A"], JP)
        grad = grad + ca.mtimes(JP.T, nd["c"])
    jac_g = ca.Function("nodal_jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g_x"])
    # dense: Ipopt's interface copies grad_f_x into a dense array; a sparse output (zeros of the lifted
    # variables) would leave those entries uninitialized (non-deterministic iterates)
    grad_f = ca.Function("nodal_grad_f", [x, p], [f, ca.densify(grad)], ["x", "p"], ["f", "grad_f_x"])

    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.numel())
    H = ca.MX(x.numel(), x.numel())
    for nd in node:
        mu = ca.reshape(ca.mtimes(nd["A"].T, lam_g) + lam_f * nd["c"], nd["ny"], nd["gr"].K)
        BD = _blockdiag(mapped(nd["FH"], nd, mu), nd["nu"])
        H = H + ca.mtimes(nd["P"].T, ca.mtimes(BD, nd["P"]))
    hess = ca.Function("nodal_hess_lag", [x, p, lam_f, lam_g], [ca.triu(H)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    out = {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess}
    if any(nd["FGN"] is not None for nd in node):
        # Gauss-Newton: the objective's least-squares curvature sum_k c_k 2 J_r^T J_r only (positive
        # semi-definite; the constraints' curvature and the groups without a residual are left out)
        H = ca.MX(x.numel(), x.numel())
        for nd in (nd for nd in node if nd["FGN"] is not None):
            K, nu = nd["gr"].K, nd["nu"]
            c = np.array(ca.densify(nd["c"])).ravel()
            wk = c[nd["cost_row"] + nd["ny"] * np.arange(K)]
            scale = ca.DM(np.repeat(wk, nu)).T
            Mk = mapped(nd["FGN"], nd) * ca.repmat(scale, nu, 1)
            H = H + ca.mtimes(nd["P"].T, ca.mtimes(_blockdiag(lam_f * Mk, nu), nd["P"]))
        out["hess_gauss_newton"] = ca.Function("nodal_hess_gn", [x, p, lam_f, lam_g], [ca.triu(H)],
                                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    return nlp, out
