"""solve(should_stop=...): a stop asked for during the NLP build ends the solve promptly with a normal,
marked result (``User_Requested_Stop``), never an exception; a real (coarsest-grid) problem."""
import json
import time

import pytest

from solver import nodal, ocp
from solver.problem import RunningProblem, SolverOptions
from solver.solve import solve

TINY = SolverOptions(max_iter=50, hessian="limited-memory", n_ctrl_support=5, n_ctrl_flight=5, n_support_nodes=8,
                     tol=1e-10, constr_viol_tol=1e-10)


def _problem():
    return RunningProblem.preset("paper-normal", options=TINY)


def _stopped_before_ipopt(sol, p):
    d = sol.to_dict()
    assert not sol.success and sol.status == "User_Requested_Stop" and sol.iterations == 0
    assert set(d) == {"request", "solver"}  # no iterate exists before Ipopt starts
    assert d["solver"]["success"] is False and d["solver"]["status"] == "User_Requested_Stop"
    assert RunningProblem.model_validate(json.loads(json.dumps(d, allow_nan=False))["request"]) == p


def test_stop_before_the_build():
    p = _problem()
    t0 = time.perf_counter()
    sol = solve(p, should_stop=lambda: True)
    assert time.perf_counter() - t0 < 0.5  # nothing was built
    _stopped_before_ipopt(sol, p)


@pytest.mark.slow
def test_stop_inside_the_initial_guess_fit(monkeypatch):
    """The stop turns True at the fit's first residual evaluation (its second check: one on entry, one at
    every residual and Jacobian evaluation); solve() returns at once, the fit does not go on."""
    p = _problem()
    entered, in_fit, flipped = [], [], []
    real_fit = ocp.fit_support

    def fit(*args, **kwargs):
        entered.append(True)
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(ocp, "fit_support", fit)

    def should_stop():
        if entered:
            in_fit.append(time.perf_counter())
            if len(in_fit) == 2:
                flipped.append(time.perf_counter())
        return bool(flipped)

    sol = solve(p, should_stop=should_stop)
    back = time.perf_counter()
    assert len(in_fit) == 2 and flipped  # the fit did not go on (its every evaluation asks)
    assert back - flipped[0] < 3.0  # of which ~1 s is freeing the NLP's expression graphs on return
    _stopped_before_ipopt(sol, p)
    assert sol.build_time_s > 0.5  # the transcription and the derivatives were built before the stop


def test_stop_between_the_node_groups_derivatives(monkeypatch):
    """The derivative construction is asked between node groups (``solver.stopping``): a stop that turns
    True while the first group is differentiated ends the solve before a second group is (whichever groups
    the compiled cache, if any, leaves to symbolic differentiation)."""
    p = _problem()
    groups, flipped = [], []
    real = nodal.derivative_functions

    def derivative_functions(gr):
        groups.append(gr.name)
        flipped.append(True)
        return real(gr)

    monkeypatch.setattr(nodal, "derivative_functions", derivative_functions)
    sol = solve(p, should_stop=lambda: bool(flipped))
    assert len(groups) == 1, groups
    _stopped_before_ipopt(sol, p)


@pytest.mark.slow
def test_stop_during_ipopt_is_ipopts_own_stop():
    p = _problem()
    seen = []
    sol = solve(p, progress=lambda pr: seen.append(pr) and False, should_stop=lambda: len(seen) >= 3)
    d = sol.to_dict()
    assert not sol.success and sol.status == "User_Requested_Stop"
    assert d["solver"]["iterations"] == len(seen) - 1 == 2  # stopped at the callback of Ipopt's iteration 2
    for key in ("gait", "trajectory", "stride", "checks", "design"):
        assert key in d  # a stop inside Ipopt keeps the last iterate, as before
