"""solve(should_stop=...): a stop asked for during the NLP build ends the solve promptly with a normal,
marked result (``User_Requested_Stop``), never an exception; a real (coarsest-grid) problem."""
import json
import time

import pytest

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
def test_stop_inside_the_initial_guess_fit():
    """The stop turns True at the fit's first residual evaluation (the 6th check: entry, after the
    transcription, after the derivatives, after nlpsol, before the fit); solve() returns at once."""
    p = _problem()
    calls, flipped = [], []

    def should_stop():
        calls.append(time.perf_counter())
        if len(calls) == 6:
            flipped.append(time.perf_counter())
        return bool(flipped)

    sol = solve(p, should_stop=should_stop)
    back = time.perf_counter()
    assert len(calls) == 6 and flipped  # the fit did not go on (its every evaluation asks)
    assert back - flipped[0] < 3.0  # of which ~1 s is freeing the NLP's expression graphs on return
    _stopped_before_ipopt(sol, p)
    assert sol.build_time_s > 0.5  # the transcription, derivatives and nlpsol were built before the stop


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
