"""``solve(problem) -> Solution``: build the NLP, run Ipopt, and always return a result that says how it went.

The result JSON (:meth:`Solution.to_dict`) holds ``request, gait, solver, model, trajectory, stride,
checks, design``.  ``design`` carries the raw B-spline control points: passing a previous result as
``warm_start`` reuses them (refitted if the control-point counts differ).
"""
from __future__ import annotations

import math
import platform
import time
from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import casadi as ca
import numpy as np

from . import bspline, stopping
from .dynamics import center_of_mass
from .ocp import Transcription
from .problem import RunningProblem
from .urdf import to_urdf

__all__ = ["solve", "Solution", "Progress"]


@dataclass(frozen=True)
class Progress:
    iteration: int
    objective: float
    inf_pr: float
    inf_du: float
    elapsed_s: float


class _IterationCallback(ca.Callback):
    """Ipopt iteration callback (casadi): reports progress; a truthy return of ``fn`` stops Ipopt."""

    def __init__(self, nx, ng, fn):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.fn = nx, ng, fn
        self.solver = None
        self.t0 = time.perf_counter()
        self.iteration = 0
        self.construct("iteration_callback", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        inf_pr = inf_du = float("nan")
        k = self.iteration
        if self.solver is not None:
            try:
                it = self.solver.stats()["iterations"]
                inf_pr, inf_du = float(it["inf_pr"][-1]), float(it["inf_du"][-1])
                k = len(it["inf_pr"]) - 1          # Ipopt's own iteration number
            except Exception:  # stats not yet populated on the first call
                pass
        p = Progress(k, float(arg[1]), inf_pr, inf_du, time.perf_counter() - self.t0)
        self.iteration += 1
        stop = bool(self.fn(p)) if self.fn else False
        return [1 if stop else 0]


def _versions():
    import pydantic
    from . import FORMULATION
    return {"runpredict": "0.1.0", "formulation": FORMULATION, "casadi": ca.__version__, "ipopt": "bundled with casadi",
            "numpy": np.__version__, "pydantic": pydantic.__version__, "python": platform.python_version()}


@dataclass
class Solution:
    problem: RunningProblem
    success: bool
    status: str
    iterations: int
    objective: float
    max_constraint_violation: float
    build_time_s: float
    solve_time_s: float
    data: dict = field(repr=False)
    # a stage whose result may only be needed as the next stage's start holds its design and solver
    # numbers, and this to compute the rest (trajectory, stride, checks) if it is returned after all
    pending: Optional[Callable[[], dict]] = field(default=None, repr=False)

    def to_dict(self) -> dict:
        return self.data

    def complete(self) -> "Solution":
        """Compute what a deferred stage left out (see ``_solve_once``'s ``defer_result``); its request
        and solver numbers stay."""
        if self.pending is not None:
            keep = {k: self.data[k] for k in ("request", "solver") if k in self.data}
            self.data.update(self.pending())
            self.data.update(keep)
            self.pending = None
        return self


def _lists(a):
    return np.asarray(a, float).tolist()


# The second stage starts at a converged neighbour: the paper's backpack case needed 104 iterations; one
# that has not converged by this many is stuck (ill-conditioned every-sample conditions), and the
# first stage's gait is returned instead (see solve).
STAGE2_MAX_ITER = 250

# The linear-spring path of the spring continuation (see _solve_spring_continuation): this many Ipopt
# iterations, converged or not.
SPRING_PATH_MAX_ITER = 25

# Ipopt's dual step in both stages of the spring continuation: the step length that minimizes the dual
# infeasibility (``alpha_for_y`` "min-dual-infeas") instead of the primal step length.  Measured
# 2026-12-19 night on the two lower-body presets and the 16-case robustness grid (18 cold solves,
# iterations counted, bench/RESULTS.md): 2021 -> 1587 iterations in all, every case converged, the
# optima's costs -2.5 % (geometric mean; 7 lower, 7 higher, by -33 ... +7 %), and 17 of 18 swing knees
# flexed beyond the stance peak (15 before; 2 m/s 20 kg 1.60 m went from 16 to 74 deg at a third less
# cost).  Only in the second stage: 1814 iterations.
SPRING_ALPHA_FOR_Y = "min-dual-infeas"

# How Ipopt's multipliers start in the spring continuation's second stage (primal start: the path's
# iterate): the bound multipliers from the barrier parameter (z = mu / slack, ``bound_mult_init_method``
# "mu-based") with ``mu_init`` 1e-3, instead of Ipopt's constant 1.  The path's iterate is no near start
# by the flight continuation's measure (STAGE2_NEAR_BW_M: paper-backpack's violates the limited problem
# by 0.26 BW m, paper-normal's by 0.04), but this start was the faster one on it all the same.  Measured
# 2026-12-22 on an Intel Xeon host (cold, compiled code; bench/RESULTS.md, bench/ROBUSTNESS.md):
# paper-backpack 103 -> 51 iterations to the same optimum (0.004561388, 9 significant digits),
# paper-normal 47 -> 43 (the same), paper-fullbody 80 -> 80 (0.0058665 -> 0.0058138, 8 % slower); the 16-case
# robustness grid 1794 -> 1408 iterations, 16 of 16 converged both ways, the optima within -27 ... +4 %
# (median +0.35 %; 3 m/s 20 kg 1.60 m 0.014233 -> 0.010448), two CoP warnings each way, no stiff-legged
# swing either way.  mu_init 1e-4 instead: paper-backpack 62 iterations, paper-normal 46.
SPRING_STAGE2_START = {"mu_init": 1e-3, "bound_mult_init_method": "mu-based"}
# ... at most this many iterations; a second stage that has not converged by then is run again from the
# same path iterate with Ipopt's constant start (the start before 2026-12-22.2) and the rest of the
# budget, and ``solver.stages`` reports the three.  Measured 2026-12-22: 2.10 m 75 kg 15 kg at 5 m/s
# stalled with the mu-based start (mu at its minimum 1e-11 from the 70th iteration, the dual
# infeasibility stuck at ~0.07, 1475 iterations to Maximum_Iterations_Exceeded), where the constant
# start converges in 158 (0.051370).  The converged second stages of the grid and the presets took at
# most ~110.
SPRING_STAGE2_START_MAX_ITER = 250

# A converged gait that swings stiff-legged (the swing knee's peak no higher than the stance knee's) is
# solved once more from a path stopped after this many iterations, and the cheaper converged result is
# kept (_second_path_if_stiff).  Which local optimum a solve reaches is rounding-sensitive: on 2026-12-22's
# AMD host the unchanged code swung stiff-legged in two robustness cases that had flexed swings the day
# before on another host, and moving the support nodes by 1 ulp turned 2 m/s 20 kg 1.60 m from 0.004655
# (swing 64 deg) into 0.007237 (21 deg).  The stiff optima were the dearer ones each time, so the cost
# chooses: with the path at 15 iterations, 3 m/s 20 kg 1.90 m went from 0.016609 (swing 22 deg) to 0.016383
# (58 deg), 4 m/s 0 kg 1.90 m from 0.034752 (41) to 0.033771 (76), 3 m/s 0 kg 1.60 m (1-ulp nodes) from
# 0.017620 (30) to 0.017524 (56); 2 m/s 20 kg 1.60 m (1-ulp nodes) stayed stiff with 15, 20 or 35
# (0.0071-0.0072).  bench/ROBUSTNESS.md.
STIFF_SWING_PATH_MAX_ITER = 15

# The mid-swing clearance (``SolverOptions.swing_clearance_m``) is imposed in the requested problem only,
# not on the spring continuation's linear-spring path (stage 1 holds the swing foot >= 0).  Measured
# 2026-12-20 with 1 cm on the 16-case robustness grid and the three presets (cold, one solve per core):
# imposed in both stages, three grid cases found stiff-legged swings (2 m/s 20 kg 1.60 m: swing knee 74 ->
# 15 deg at +48 % cost; 3 m/s 0 kg 1.60 m: 109 -> 22 deg, +16 %; 3 m/s 20 kg 1.60 m: 54 -> 29 deg); in
# stage 2 only, each of those kept a flexed swing (57, 61, 51 deg) at -6 %, -7 % and +0 % of the cost
# without the clearance; 14 of the 16 optima cost at most 1 % more than without it (four of them 4-8 %
# less), one 1.7 % and one 8 % more; the presets kept their gaits (cost: paper-normal +0.1 %,
# paper-backpack -1.6 %, paper-fullbody +0.1 %).  docs/gait-quality.md, "The swing foot skimmed the ground".
SWING_CLEARANCE_PATH = 0.0

# full55's linear-spring path runs on this many *uniform* support nodes (``support_nodes_on_knots`` false:
# the placement of 2026-12-20) whenever the requested problem has at least as many (the default 22 on the
# splines' knots, or every sample, ``n_support_nodes`` null); the requested problem then builds its own
# transcription and starts from the path's design.  The path is rounding-sensitive, measured on
# paper-fullbody, cold: on every sample it diverged (17 iterations in the 600 s wall-time limit;
# docs/gait-quality.md, "The CoP between the support nodes"); on 22 knot-aligned nodes it diverged the same
# way (2026-12-21: the dual infeasibility 2e2 -> 2e9, lg(rg) 8, its 25 iterations in 138 s against 12 s);
# on 20 knot-aligned nodes it converged alone but diverged inside one fresh-clone test suite.  On 20 uniform
# nodes it is the path every solve of 2026-12-20 took, suites included: the default paper-fullbody then
# takes 80 iterations (25 + 55; CoP 2.8 mm beyond its band on the fine grid), every sample 90 (25 + 65).
# lower26 keeps its path on the requested grid: a 20-node path lost on the robustness grid (two
# stiff-legged swings, four CoP warnings), and from one paper-normal's every-sample optimum strayed 2.5 cm
# from the band between the samples (0.7 cm from its own path).
PATH_NODES_FULL55 = 20

# what ``solver.stages`` reports of each stage
_STAGE_KEYS = ("status", "iterations", "objective", "max_constraint_violation", "build_time_s", "solve_time_s")


def _stage(sol: "Solution", **extra) -> dict:
    """One entry of ``solver.stages``: the stage's own solver numbers and ``extra``."""
    sv = sol.data["solver"]
    return {**{k: sv[k] for k in _STAGE_KEYS if k in sv}, **extra}


def _spread_flight_nodes(o) -> int:
    """The first stage's number of flight nodes with the rotational dynamics imposed."""
    return max(2, o.n_ctrl_flight - 2)


def _after(progress, n: int):
    """``progress`` for a stage that follows ``n`` iterations: its iteration numbers continue the count."""
    return lambda p: progress(replace(p, iteration=p.iteration + n + 1)) if progress else False


def _chained(problem, out: "Solution", *solves: "Solution", **report) -> "Solution":
    """``out`` (one of the ``solves``' solutions: the stages, or two attempts) as the answer to
    ``problem``: its request, ``report`` in its ``solver`` (``stages=`` or ``attempts=``), and the
    iterations and times of all the solves together."""
    out.data["request"] = problem.model_dump(mode="json")
    out.problem = problem
    sv = out.data["solver"]
    sv.update(report)
    sv["iterations"] = out.iterations = sum(x.iterations for x in solves)
    sv["build_time_s"] = out.build_time_s = sum(x.build_time_s for x in solves)
    sv["solve_time_s"] = out.solve_time_s = sum(x.solve_time_s for x in solves)
    return out

# How the second stage starts Ipopt from the first stage's optimum (primal only: stage 1's multipliers
# made it slower, bench/RESULTS.md).  That optimum violates only the new rows, the flight rotational
# dynamics between the spread nodes (BW m).  With Ipopt's default bound multipliers (all 1) the adaptive
# barrier parameter jumped from mu_init 1e-4 to ~0.3 in the first iterations (the complementarity of a
# slack of ~0.1 with a multiplier of 1) and the iterate climbed away, to ~6x the objective, before it came
# back.  When the start is near (violation <= STAGE2_NEAR_BW_M), the bound multipliers are set from the
# barrier parameter instead (z = mu / slack, Ipopt's bound_mult_init_method "mu-based") with mu_init 1e-3:
# measured 2026-12-18 on the 18 cases (the two lower-body presets and the robustness grid), the 8 starts
# at 0.022-0.047 BW m (every 2 m/s case, paper-normal 0.041, paper-backpack 0.025, two of the 3 m/s ones)
# took 113 fewer second-stage iterations (464 -> 351; paper-normal 42 -> 13, paper-backpack 56 -> 32;
# one case +10), the same optima within 4 %.  Farther starts (the other 3-5 m/s ones, 0.056-0.18 BW m)
# were slower so (+102 iterations over 10), slower still with mu_init 1e-2 (+230 over the twelve 3-5 m/s
# cases), so they keep Ipopt's multipliers and mu_init 1e-4.
STAGE2_NEAR_BW_M = 0.05
STAGE2_NEAR_MU_INIT = 1e-3
STAGE2_FAR_MU_INIT = 1e-4


def solve(problem: RunningProblem, progress: Optional[Callable[[Progress], bool]] = None,
          warm_start: Optional[dict] = None, *, should_stop: Optional[Callable[[], bool]] = None) -> Solution:
    """Solve one running step; never raises for a solver failure (the result carries the status).

    Continuation in the flight constraints (``SolverOptions.flight_continuation``, on by default when
    the rotational flight dynamics are to hold at every flight sample and no warm start is given): first
    solve with them at ``n_ctrl_flight - 2`` evenly spread flight nodes, then solve the requested problem
    from that solution.  Measured: with the every-sample conditions from the cold guess, long flights
    (4 m/s, 24-27 flight samples; the paper's backpack case) did not converge within 900 s, while the
    spread-node problem converged on all 9 cases tried.  ``solver.stages`` in the result reports both.
    When the second stage does not converge but the first did, the first stage's gait is returned
    (``success`` true) with a line in ``solver.warnings`` saying that its flight dynamics hold at the
    spread nodes only; ``checks`` reports the residual between them.  Iteration and wall-time limits
    are for both stages together.  The second stage reuses the first stage's node functions, and how
    its Ipopt multipliers start depends on how near that start is (``STAGE2_NEAR_BW_M``; reported in
    ``solver.stages[1]``).

    With strain-limited stance springs (the default) and no warm start, a 25-iteration linear-spring
    path comes first and the requested problem starts from its iterate (:func:`_solve_spring_continuation`).
    If that converges to a stiff-legged swing, the problem is solved once more from a 15-iteration path
    and the cheaper converged optimum is returned (:func:`_second_path_if_stiff`, ``solver.attempts``).
    """
    o = problem.options
    limited = o.stance_spring_limit_knee_deg is not None or o.stance_spring_limit_ankle_deg is not None
    if limited and warm_start is None and o.stance_spring_nm_per_rad_per_kg > 0:
        t0 = time.perf_counter()
        first = _solve_spring_continuation(problem, progress, should_stop)
        return _warn_gait(_second_path_if_stiff(problem, first, progress, should_stop, t0))
    return _warn_gait(_solve_flight_continuation(problem, progress, warm_start, should_stop))


# solver.attempts' status of a second solve the budget left no room for
NOT_RUN = "not run: no budget left"


def _stiff_swing(sol: Solution) -> bool:
    """The converged gait's swing knee flexes no more than its stance knee (``checks.knee_deg``)."""
    k = sol.data.get("checks", {}).get("knee_deg")
    return bool(k) and k["swing_max"] <= k["stance_max"]


def _attempt(sol: Solution, path_max_iter: int) -> dict:
    """One entry of ``solver.attempts``."""
    k = sol.data.get("checks", {}).get("knee_deg") or {}
    return {"path_max_iter": path_max_iter, "status": sol.status, "iterations": sol.iterations,
            "objective": sol.data["solver"].get("objective"), "knee_stance_max_deg": k.get("stance_max"),
            "knee_swing_max_deg": k.get("swing_max")}


def _second_path_if_stiff(problem: RunningProblem, first: Solution, progress, should_stop, t0: float) -> Solution:
    """A converged gait that swings stiff-legged is solved once more, from a linear-spring path stopped
    after ``STIFF_SWING_PATH_MAX_ITER`` iterations instead of ``SPRING_PATH_MAX_ITER``, within what is
    left of the budget; the converged result of lower cost is returned, and ``solver.attempts`` reports
    both (``chosen``), with ``iterations`` and the times for both together.  A stop asked for during the
    second solve is honoured (its result is returned, status ``User_Requested_Stop``)."""
    if not first.success or not _stiff_swing(first):
        return first
    o = problem.options
    left = o.max_wall_time_s - (time.perf_counter() - t0)
    n = first.iterations
    if left <= 1.0 or n >= o.max_iter:
        first.data["solver"]["attempts"] = [{**_attempt(first, SPRING_PATH_MAX_ITER), "chosen": True},
                                            {"path_max_iter": STIFF_SWING_PATH_MAX_ITER, "status": NOT_RUN,
                                             "chosen": False}]
        return first
    p2 = problem.model_copy(update={"options": o.model_copy(update={"max_wall_time_s": left,
                                                                     "max_iter": o.max_iter - n})})
    second = _solve_spring_continuation(p2, _after(progress, n + 1), should_stop,
                                        path_max_iter=STIFF_SWING_PATH_MAX_ITER)
    if second.status == "User_Requested_Stop":
        best = second
    else:
        best = second if second.success and second.objective < first.objective else first
    attempts = [{**_attempt(first, SPRING_PATH_MAX_ITER), "chosen": best is first},
                {**_attempt(second, STIFF_SWING_PATH_MAX_ITER), "chosen": best is second}]
    return _chained(problem, best, first, second, attempts=attempts)


def _warn_gait(sol: Solution) -> Solution:
    """Lines in ``solver.warnings`` when a converged gait fails a test a biomechanist would apply to it
    (only for a converged gait: an unconverged iterate is no gait to judge, and its status says so already).

    * The issue's running test that ``checks.knee_deg`` measures: the knee flexed in stance and more in
      swing.  A stiff-legged swing (its peak below the stance peak) is what the optimum does at some speeds
      and sizes (docs/gait-quality.md); the result says so rather than passing it off as a runner's gait.
    * The CoP more than ``COP_WARN_M`` outside its band around the rolling contact line at a reported
      sample (``checks.max_cop_outside_band_m_samples``).  The contact rules hold at the support nodes;
      between them the optimum can move the CoP towards the ankle, behind the ball, where the sole is off
      the ground, a ground force no foot can apply (measured 2026-12-20 on paper-normal with 20 uniform
      nodes: up to 6.5 cm behind the ball with the heel 3 cm up, docs/gait-quality.md, "The CoP between
      the support nodes").  The nodes on the splines' knots hold it within 2 mm on the lower-body presets;
      the 5 m/s cases without a pack still stray 1.4 cm ("Support nodes on the knots").  More nodes per
      knot interval, or ``n_support_nodes`` null (every sample), hold it closer.
    * A foot point more than ``PENETRATION_WARN_M`` under the ground on the fine grid
      (``checks.min_clearance_m_fine_grid``): the clearance rows hold at the nodes only; between them the
      defaults dip 0.3-0.6 mm (the push-off toe just after take-off; docs/gait-quality.md, "The swing foot
      skimmed the ground")."""
    if not sol.success:
        return sol
    c = sol.data.get("checks", {})
    warn = []
    k = c.get("knee_deg")
    if _stiff_swing(sol):
        att = sol.data["solver"].get("attempts")
        if not att:
            again = ""
        elif att[-1]["status"] == NOT_RUN:
            again = " (no budget was left for a second solve: solver.attempts)"
        else:
            again = " (the cheaper of two solves from different paths: solver.attempts)"
        warn.append(f"stiff-legged swing: the swing knee flexes to {k['swing_max']:.0f} deg, no more than the "
                    f"stance knee ({k['stance_max']:.0f} deg); runners flex it more in swing (checks.knee_deg)"
                    f"{again}")
    out = c.get("max_cop_outside_band_m_samples")
    if out is not None and out > COP_WARN_M:
        o = sol.problem.options
        nodes = "every support sample" if o.n_support_nodes is None else f"the {o.n_support_nodes} support nodes"
        warn.append(f"CoP outside its band: up to {100 * out:.1f} cm beyond +-{100 * o.cop_band_m:.0f} cm around "
                    f"the rolling contact line at the reported samples (the contact rules hold at {nodes}; "
                    f"more n_support_nodes per knot interval, or null for every sample, hold it closer; "
                    f"checks.max_cop_outside_band_m_samples)")
    low = c.get("min_clearance_m_fine_grid")
    if low is not None and low < -PENETRATION_WARN_M:
        warn.append(f"a foot point goes {1000 * -low:.1f} mm into the ground between the nodes, where the "
                    f"clearance rows do not reach (checks.min_clearance_m_fine_grid)")
    if warn:
        sol.data["solver"].setdefault("warnings", []).extend(warn)
    return sol


def _solve_spring_continuation(problem: RunningProblem, progress, should_stop,
                               path_max_iter: Optional[int] = None) -> Solution:
    """Strain-limited stance springs (``SolverOptions.stance_spring_limit_knee_deg`` / ``_ankle_deg``, the
    default), no warm start: a short path with linear springs first, then the requested problem.

    Stage 1: linear springs, the flight's rotational dynamics at ``n_ctrl_flight - 2`` spread nodes (as the
    flight continuation's first stage), at most ``SPRING_PATH_MAX_ITER`` Ipopt iterations: it is a path into
    the basin, not a solution (its status is usually Maximum_Iterations_Exceeded, and that is fine).
    Stage 2: the requested problem, from stage 1's iterate, with the remaining budget, Ipopt's bound
    multipliers starting from its barrier parameter (``SPRING_STAGE2_START``); one that has not converged
    after ``SPRING_STAGE2_START_MAX_ITER`` iterations is run again from the same iterate with Ipopt's
    constant start (a third entry in ``solver.stages``).  The mid-swing
    clearance (``swing_clearance_m``) holds in stage 2 only (``SWING_CLEARANCE_PATH``); full55's path runs on
    ``PATH_NODES_FULL55`` (20) uniform support nodes when the requested problem has as many or more.

    Measured 2026-12-19 (docs/gait-quality.md), limits 18 / 15 deg: from the cold guess, paper-backpack
    converged to a stiff-legged swing (knee 21 deg) at 0.0081; started from linear-spring iterates, to a
    flexed swing (59-63 deg) at 0.0045-0.0047.  Stopping the linear path after 25 iterations instead of
    solving it (two stages, 43-87 iterations) reached the same optima or better, in fewer iterations in
    all: paper-normal 25 + 32, paper-backpack 25 + 60 (with Ipopt's default dual step; both stages now
    take the dual step of ``SPRING_ALPHA_FOR_Y``: 25 + 39 and 25 + 55).  ``solver.stages`` reports both
    stages (``stance_spring_limits_deg``: None for the linear path; ``alpha_for_y``; stage 2's ``mu_init`` and
    ``bound_mult_init_method``).  The result is always the requested
    problem's, converged or not: never the linear path's iterate in its place."""
    o = problem.options
    t0 = time.perf_counter()
    path_max_iter = SPRING_PATH_MAX_ITER if path_max_iter is None else path_max_iter
    every = o.flight_continuation and o.n_flight_dynamics_nodes is None
    nodes0, knots0 = o.n_support_nodes, o.support_nodes_on_knots
    if problem.model == "full55" and (nodes0 is None or nodes0 >= PATH_NODES_FULL55):
        nodes0, knots0 = PATH_NODES_FULL55, False
    p0 = problem.model_copy(update={"options": o.model_copy(update={
        "stance_spring_limit_knee_deg": None, "stance_spring_limit_ankle_deg": None,
        "swing_clearance_m": SWING_CLEARANCE_PATH,   # the path lets the swing foot skim the ground
        "n_support_nodes": nodes0, "support_nodes_on_knots": knots0,
        "n_flight_dynamics_nodes": _spread_flight_nodes(o) if every else o.n_flight_dynamics_nodes,
        "max_iter": min(path_max_iter, o.max_iter)})})
    ipopt = {"ipopt.alpha_for_y": SPRING_ALPHA_FOR_Y}
    # the path's trajectory and checks are computed only if its iterate is returned (a stop, the budget)
    s0, tr0 = _solve_once(p0, progress, None, should_stop, ipopt=ipopt, defer_result=True)
    s0.data["request"] = problem.model_dump(mode="json")
    s0.problem = problem
    if s0.status == "User_Requested_Stop" or "design" not in s0.data:
        return s0.complete()
    stage1 = _stage(s0, n_flight_dynamics_nodes=p0.options.n_flight_dynamics_nodes, stance_spring_limits_deg=None,
                    alpha_for_y=SPRING_ALPHA_FOR_Y, swing_clearance_m=SWING_CLEARANCE_PATH, n_support_nodes=nodes0,
                    support_nodes_on_knots=knots0, path_max_iter=path_max_iter)
    n0 = s0.iterations

    def left():   # wall time left of the budget for all stages
        return o.max_wall_time_s - (time.perf_counter() - t0)
    if left() <= 1.0 or n0 >= o.max_iter:   # the budget is for both stages: the path's iterate is no answer
        st = "Maximum_Iterations_Exceeded" if n0 >= o.max_iter else "Maximum_WallTime_Exceeded"
        s0.data["solver"].update(success=False, status=st, stages=[stage1])
        s0.success, s0.status = False, st
        return s0.complete()
    # the node functions are reused when the grid is the same; else stage 2 starts from stage 1's design
    reuse = tr0 if (nodes0, knots0) == (o.n_support_nodes, o.support_nodes_on_knots) else None

    def stage2(start: dict, n_before: int, cap: int, reported: int):
        p1 = problem.model_copy(update={"options": o.model_copy(update={
            "max_wall_time_s": left(), "max_iter": min(o.max_iter - n_before, cap)})})
        # progress numbers continue after the last one reported (each stage reports its iteration 0 too)
        s = _solve_once(p1, _after(progress, reported), s0.data, should_stop, reuse=reuse,
                        ipopt={**ipopt, **{f"ipopt.{k}": v for k, v in start.items()}})[0]
        return s, _stage(s, n_flight_dynamics_nodes=o.n_flight_dynamics_nodes,
                         stance_spring_limits_deg=[o.stance_spring_limit_knee_deg, o.stance_spring_limit_ankle_deg],
                         alpha_for_y=SPRING_ALPHA_FOR_Y, swing_clearance_m=o.swing_clearance_m,
                         n_support_nodes=o.n_support_nodes, support_nodes_on_knots=o.support_nodes_on_knots,
                         mu_init=start.get("mu_init"), bound_mult_init_method=start.get("bound_mult_init_method",
                                                                                         "constant"))
    s1, st2 = stage2(SPRING_STAGE2_START, n0, SPRING_STAGE2_START_MAX_ITER, n0)
    n1 = n0 + s1.iterations
    stalled = s1.status == "Maximum_Iterations_Exceeded" and n1 < o.max_iter and left() > 1.0
    if not stalled:
        return _chained(problem, s1, s0, s1, stages=[stage1, st2])
    s2, st3 = stage2({}, n1, o.max_iter, n1 + 1)    # Ipopt's own start, the rest of the budget
    return _chained(problem, s2, s0, s1, s2, stages=[stage1, st2, st3])


def _solve_flight_continuation(problem: RunningProblem, progress, warm_start, should_stop) -> Solution:
    """:func:`solve` without the spring continuation: the flight continuation (see :func:`solve`) when it
    applies, else one Ipopt solve."""
    o = problem.options
    if not (o.flight_continuation and o.n_flight_dynamics_nodes is None and warm_start is None):
        return _solve_once(problem, progress, warm_start, should_stop)[0]
    t0 = time.perf_counter()
    p1 = problem.model_copy(update={"options": o.model_copy(
        update={"n_flight_dynamics_nodes": _spread_flight_nodes(o)})})
    s1, tr1 = _solve_once(p1, progress, None, should_stop)
    s1.data["request"] = problem.model_dump(mode="json")
    s1.problem = problem
    if s1.status == "User_Requested_Stop" or "design" not in s1.data:
        return s1
    left = o.max_wall_time_s - (time.perf_counter() - t0)
    n1 = s1.iterations
    stage1 = _stage(s1, n_flight_dynamics_nodes=p1.options.n_flight_dynamics_nodes)
    if left <= 1.0 or n1 >= o.max_iter:   # the budget (iterations, wall time) is for both stages
        s1.data["solver"]["stages"] = [stage1]
        return s1
    p2 = problem.model_copy(update={"options": o.model_copy(update={"max_wall_time_s": left,
                                                                     "max_iter": min(o.max_iter - n1, STAGE2_MAX_ITER)})})
    s2 = _solve_once(p2, _after(progress, n1), s1.data, should_stop, reuse=tr1, measure_start=True)[0]
    stage2 = _stage(s2, n_flight_dynamics_nodes=None, **s2.data["solver"].pop("start", {}))
    fallback = not s2.success and s1.success and s2.status != "User_Requested_Stop"
    if fallback:
        # keep the converged spread-node gait, and say so: its flight moment residual between the nodes
        # is in checks (max_flight_rotational_residual_bw_m_fine_grid)
        kf = len(s1.data["trajectory"]["time_s"]) - sum(s1.data["trajectory"]["contact"]["right"])
        s1.data["solver"]["warnings"] = [
            f"flight dynamics hold at {stage1['n_flight_dynamics_nodes']} spread flight nodes, not at every "
            f"flight sample (~{kf}): the every-sample problem did not converge from this solution "
            f"({stage2['status']}); see checks.max_flight_rotational_residual_bw_m_fine_grid"]
    return _chained(problem, s1 if fallback else s2, s1, s2, stages=[stage1, stage2])


def _solve_once(problem: RunningProblem, progress, warm_start, should_stop,
                reuse: Optional[Transcription] = None, measure_start: bool = False, ipopt: Optional[dict] = None,
                defer_result: bool = False):
    """One Ipopt solve of ``problem`` (see :func:`solve`): ``(Solution, Transcription or None)``.

    ``defer_result``: the result holds only ``design`` and ``solver`` until ``Solution.complete()`` (the
    spring continuation's path: its iterate is usually only the next stage's start).

    ``reuse``: an earlier stage's transcription whose node functions are reused (``for_problem``).
    ``measure_start``: the flight continuation's second stage, whose start decides how Ipopt's multipliers
    start (``STAGE2_NEAR_BW_M``).  ``ipopt``: Ipopt options of this stage on top of the common ones.

    ``progress`` is called at every Ipopt iteration; a truthy return stops Ipopt (``User_Requested_Stop``).
    ``should_stop`` (no arguments) is asked before and after each stage of the NLP build (transcription,
    derivative construction, initial guess, ``nlpsol``), within them between their pieces (the node functions,
    each node group's derivatives, every evaluation of the guess's least-squares fit: :mod:`solver.stopping`),
    and at every Ipopt iteration; once it returns True the solve ends as if ``progress`` had stopped Ipopt: status
    ``User_Requested_Stop``, success False.  A stop before Ipopt started has no iterate: its result JSON
    holds only ``request`` and ``solver`` (see :func:`_stopped_before_ipopt`).
    """
    t0 = time.perf_counter()
    o = problem.options
    try:
        # the check is asked between the pieces of each stage too (solver.stopping: the node functions,
        # each node group's symbolic derivatives, every evaluation of the guess's fit)
        with stopping.stop_when(should_stop):
            stopping.check()
            tr = Transcription(problem) if reuse is None else reuse.for_problem(problem)
            stopping.check()
            nlp, lbx, ubx, lbg, ubg, gnames, derivatives = tr.build()
            stopping.check()
            x0 = tr.lift(tr.initial_guess() if warm_start is None else _warm_vector(tr, warm_start))
            stopping.check()
    except stopping.Stopped:
        return _stopped_before_ipopt(problem, t0), None
    start = {}
    if measure_start:   # how near the start is decides how Ipopt's multipliers start (STAGE2_NEAR_BW_M)
        g0 = np.array(derivatives["jac_g"](x0, [])[0]).ravel()
        v0 = float(np.max(_outside(g0, lbg, ubg), initial=0))
        near = v0 <= STAGE2_NEAR_BW_M
        start = {"start_max_violation": v0, "mu_init": STAGE2_NEAR_MU_INIT if near else STAGE2_FAR_MU_INIT,
                 "bound_mult_init_method": "mu-based" if near else "constant"}
    cb = _IterationCallback(nlp["x"].numel(), nlp["g"].numel(), _stop_either(progress, should_stop))
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": o.max_iter, "ipopt.max_wall_time": o.max_wall_time_s,
            "ipopt.tol": o.tol, "ipopt.constr_viol_tol": o.constr_viol_tol,
            "ipopt.linear_solver": "mumps", "iteration_callback": cb,
            # METIS fill-reducing ordering: MUMPS's automatic choice made each factorization of the
            # lifted KKT system (8k rows, paper-normal) ~1 s, 90 % of Ipopt's time; METIS: ~0.1 s
            "ipopt.mumps_pivot_order": 5,
            # MUMPS's work space: its estimate + 100 % (Ipopt's default, + 1000 %, had the kernel map and
            # zero ~10x the memory at every factorization: 2.3-2.7 s of system time in a paper-backpack
            # solve, ~15 % of its CPU, measured 2026-12-18).  Same iterates to the last digit; if the
            # estimate is ever short, Ipopt doubles the percentage and refactorizes (never seen at 100 %;
            # at 5 % it did twice; 0 % cannot grow and failed)
            "ipopt.mumps_mem_percent": 100,
            # start where the guess is (it is strictly inside the bounds and satisfies the lifting)
            "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6,
            "ipopt.mu_strategy": "adaptive", "ipopt.obj_scaling_factor": o.objective_scale,
            "ipopt.hessian_approximation": "limited-memory" if o.hessian == "limited-memory" else "exact"}
    opts.update(ipopt or {})
    if start:
        opts["ipopt.mu_init"] = start["mu_init"]
        opts["ipopt.bound_mult_init_method"] = start["bound_mult_init_method"]
    # exact derivatives assembled node by node (solver.nodal); CasADi's own would be the same, slower
    if o.derivatives == "nodal":
        opts.update({"grad_f": derivatives["grad_f"], "jac_g": derivatives["jac_g"]})
    if o.hessian in ("exact", "gauss-newton"):
        opts["hess_lag"] = derivatives["hess_lag" if o.hessian == "exact" else "hess_gauss_newton"]
    solver = ca.nlpsol("running", "ipopt", nlp, opts)
    cb.solver = solver
    if should_stop is not None and should_stop():   # nlpsol is the build's last stage
        return _stopped_before_ipopt(problem, t0), None
    build_time = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_time = time.perf_counter() - t1
    st = solver.stats()
    x = np.array(sol["x"]).ravel()
    gv = np.array(sol["g"]).ravel()
    finite = bool(np.all(np.isfinite(x)) and np.all(np.isfinite(gv)))
    if not finite:  # Invalid_Number_Detected and the like: report the start point, honestly measured
        x = np.asarray(x0, float)
        gv = np.array(ca.Function("g", [nlp["x"]], [nlp["g"]])(x)).ravel()
    rows = _outside(gv, lbg, ubg)
    viol = max(float(np.max(rows, initial=0)), float(np.max(_outside(x, lbx, ubx), initial=0)))
    worst = gnames[int(np.argmax(rows))] if len(gv) else ""
    status = st.get("return_status", "unknown")
    success = bool(st.get("success", False)) and finite
    nd = sum(tr.sizes())
    xd = x[:nd]
    data = {"design": _design(tr, xd)} if defer_result else _result(tr, xd, problem)
    data["solver"] = {
        "success": success, "status": status, "iterations": int(st.get("iter_count", cb.iteration)),
        "objective": float(sol["f"]) if finite else None, "max_constraint_violation": viol,
        "worst_constraint": worst, "build_time_s": build_time, "solve_time_s": solve_time,
        "n_variables": int(len(x)), "n_constraints": int(len(gv)), "versions": _versions(),
        # whether the node derivatives ran as compiled code from the cache (solver.compiled) or in CasADi's VM
        "compiled": {"used": bool(tr.compiled_used), "key": tr.compiled_key, "error": tr.compiled_error},
    }
    if start:
        data["solver"]["start"] = start
    return Solution(problem, success, status, data["solver"]["iterations"], data["solver"]["objective"] or math.nan,
                    viol, build_time, solve_time, data,
                    pending=(lambda: _result(tr, xd, problem)) if defer_result else None), tr


def _outside(v, lo, hi):
    """How far each entry of ``v`` lies outside its bounds ``[lo, hi]`` (0 inside; infinite bounds allowed)."""
    return np.maximum(lo - v, 0) + np.maximum(v - hi, 0)


def _stop_either(progress, should_stop):
    if should_stop is None:
        return progress
    return lambda p: bool(progress(p) if progress else False) or bool(should_stop())


def _stopped_before_ipopt(problem: RunningProblem, t0: float) -> Solution:
    """The result of a solve stopped (``should_stop``) before Ipopt started: no iterate, no trajectory."""
    build_time = time.perf_counter() - t0
    status = "User_Requested_Stop"
    data = {"request": problem.model_dump(mode="json"),
            "solver": {"success": False, "status": status, "iterations": 0, "objective": None,
                       "max_constraint_violation": None, "worst_constraint": "", "build_time_s": build_time,
                       "solve_time_s": 0.0, "n_variables": None, "n_constraints": None, "versions": _versions()}}
    return Solution(problem, False, status, 0, math.nan, math.nan, build_time, 0.0, data)


def _warm_vector(tr: Transcription, previous: dict) -> np.ndarray:
    d = previous["design"]
    Ps, Pf, prm = np.array(d["Ps"]), np.array(d["Pf"]), np.array(d["prm"])
    if Ps.shape != (tr.nj + 1, tr.ns) or Pf.shape != (tr.nj + 3, tr.nf):
        s = np.linspace(0, 1, 60)
        Ps = bspline.fit_control_points(tr.knots_s, s, (bspline.basis_matrix(
            bspline.clamped_knots(Ps.shape[1]), s) @ Ps.T)).T
        Pf = bspline.fit_control_points(tr.knots_f, s, (bspline.basis_matrix(
            bspline.clamped_knots(Pf.shape[1]), s) @ Pf.T)).T
    lbx, ubx = tr._bounds()
    return np.clip(tr.pack(Ps, Pf, prm), lbx, ubx)


def _result(tr: Transcription, x: np.ndarray, problem: RunningProblem) -> dict:
    sk, gr = tr.sk, tr.grid
    X = ca.DM(x)
    t = gr.t
    in_sup = gr.sample_in_support
    t_sup, t_fl = t[in_sup], t[~in_sup]
    sup, fl, to = tr.evaluate(X, t_sup, t_fl if len(t_fl) else np.array([gr.T]))
    S = {k: np.array(v) for k, v in sup.items()}
    Fl = {k: np.array(v) for k, v in fl.items()}
    nf_ = len(t_fl)
    W = tr.weight

    def cat(key_s, key_f, rows):
        a = S[key_s][:rows] if rows else S[key_s]
        b = Fl[key_f][:rows, :nf_] if rows else Fl[key_f][:, :nf_]
        return np.concatenate([a, b], axis=1).T

    q, qd, qdd = cat("q", "q", None), cat("qd", "qd", None), cat("qdd", "qdd", None)
    # the NLP's body has the reference mass (solver.ocp.MASS_REF_KG): the subject's forces and torques
    # are its own scaled by mass_scale (1 for a subject of that mass)
    ms = tr.mass_scale
    tau_act = cat("tau", "tau", None) * ms
    grf_r = np.concatenate([S["grf"], np.zeros((3, nf_))], axis=1).T * ms
    M_O = np.concatenate([S["m_o"], np.zeros((3, nf_))], axis=1).T * ms
    fy = grf_r[:, 1]
    loaded = fy > 1e-6 * W * ms
    cop = np.full((len(t), 3), np.nan)
    free = np.zeros(len(t))
    cop[loaded, 0] = M_O[loaded, 2] / fy[loaded]
    cop[loaded, 1] = 0.0
    cop[loaded, 2] = -M_O[loaded, 0] / fy[loaded]
    free[loaded] = (M_O[loaded, 1] - cop[loaded, 2] * grf_r[loaded, 0] + cop[loaded, 0] * grf_r[loaded, 2])
    q_ = ca.SX.sym("q", sk.nq)
    com_f = ca.Function("com", [q_], [center_of_mass(sk, q_)])
    com = np.array(com_f.map(len(t))(q.T)).T
    contact_r = in_sup.copy()  # the stance foot is on the ground for the whole support phase

    def none_nan(a):
        return [None if np.any(np.isnan(r)) else list(map(float, r)) for r in a]

    traj = {
        "time_s": _lists(t), "q": _lists(q), "qd": _lists(qd), "qdd": _lists(qdd), "tau": _lists(tau_act),
        "grf_n": {"right": _lists(grf_r), "left": _lists(np.zeros_like(grf_r))},
        "cop_m": {"right": none_nan(cop), "left": [None] * len(t)},
        "free_moment_nm": {"right": _lists(free), "left": _lists(np.zeros_like(free))},
        "zmp_m": none_nan(cop), "com_m": _lists(com),
        "contact": {"right": [bool(c) for c in contact_r], "left": [False] * (len(t) - 1) + [True]},
    }
    data = {
        "request": problem.model_dump(mode="json"),
        "gait": {k: v for k, v in tr.timing.to_dict().items()},
        "model": _model_dict(tr.subject_sk),
        "trajectory": traj,
        "stride": _stride(tr, traj),
        "checks": _checks(tr, X, traj, S),
        "design": _design(tr, x),
    }
    return data


def _design(tr: Transcription, x: np.ndarray) -> dict:
    """The design variables (control points, foot placement) as nested lists: a warm start's input."""
    Ps, Pf, prm = tr.unpack(ca.DM(x))
    return {"Ps": _lists(np.array(Ps)), "Pf": _lists(np.array(Pf)), "prm": _lists(np.array(prm).ravel())}


def _model_dict(sk) -> dict:
    return {
        "name": sk.name, "dof_names": sk.dof_names, "actuated_dof_names": sk.actuated_dof_names,
        "total_mass_kg": sk.total_mass,
        "subject": {"height_m": sk.subject.height_m, "mass_kg": sk.subject.mass_kg, "sex": sk.subject.sex,
                    "backpack_kg": sk.subject.backpack_kg},
        "segments": [{"name": s.name, "link": sk.links[s.link].name, "mass_kg": s.mass, "com_m": _lists(s.com),
                      "inertia_kgm2": _lists(s.inertia), "length_m": s.length, "pose_in_link": _lists(s.X_link_seg),
                      "tip_m": _lists(s.tip)} for s in sk.segments],
        "joint_limits_rad": {l.name: [l.lower, l.upper] for l in sk.links[3:]},
        "urdf": to_urdf(sk),
    }


def _stride(tr, traj) -> dict:
    """Two steps: the second is the first mirrored (left<->right, z -> -z) and moved one step forward."""
    sk, gr = tr.sk, tr.grid
    L = tr.timing.step_length_m
    t = np.array(traj["time_s"])
    q, qd, qdd = (np.array(traj[k]) for k in ("q", "qd", "qdd"))
    tau = np.array(traj["tau"])
    mi, ms = sk.mirror_index, sk.mirror_sign
    ai, asg = mi[6:] - 6, ms[6:]
    q2 = q[:, mi] * ms
    q2[:, 0] += L
    zflip = np.array([1.0, 1.0, -1.0])

    def mir_pts(rows, shift):
        return [None if r is None else list(np.array(r) * zflip + np.array([shift, 0, 0])) for r in rows]

    grf_r = np.array(traj["grf_n"]["right"])
    out = {
        "time_s": list(t) + list(t[1:] + gr.T),
        "q": q.tolist() + q2[1:].tolist(),
        "qd": qd.tolist() + (qd[:, mi] * ms)[1:].tolist(),
        "qdd": qdd.tolist() + (qdd[:, mi] * ms)[1:].tolist(),
        "tau": tau.tolist() + (tau[:, ai] * asg)[1:].tolist(),
        "grf_n": {"right": grf_r.tolist() + np.zeros_like(grf_r)[1:].tolist(),
                  "left": np.zeros_like(grf_r).tolist() + (grf_r * zflip)[1:].tolist()},
        "cop_m": {"right": traj["cop_m"]["right"] + [None] * (len(t) - 1),
                  "left": [None] * len(t) + mir_pts(traj["cop_m"]["right"], L)[1:]},
        "zmp_m": traj["zmp_m"] + mir_pts(traj["zmp_m"], L)[1:],
        "com_m": traj["com_m"] + [list(np.array(c) * zflip + [L, 0, 0]) for c in traj["com_m"][1:]],
        "contact": {"right": traj["contact"]["right"] + traj["contact"]["left"][1:],
                    "left": traj["contact"]["left"] + traj["contact"]["right"][1:]},
    }
    return out


def _cop_outside_band(g, fy_bw) -> float:
    """Largest distance (m) of the CoP outside its fore-aft band and lateral limits, from the contact
    rules' rows 5-8 ((bound * Fy - offset * Fy) >= 0, body weights x m; see Transcription._contact_rules)
    and the vertical force (body weights, >= F_MIN_BW where these rows are evaluated)."""
    if g.shape[1] == 0:
        return 0.0
    return float(max(0.0, np.max(-np.min(g[5:9], axis=0) / np.maximum(fy_bw, 1e-9))))


def _checks(tr, X, traj, at_samples) -> dict:
    """Physics audit on a grid 10x finer than the nodes: impulse, flight dynamics, CoP band, slip; and the
    gait's knee ranges and the DOFs on their bounds, from the samples; ``at_samples``: the support node
    outputs at the reported support samples (from :func:`_result`)."""
    gr = tr.grid
    W = tr.weight
    t_sup = np.linspace(0, gr.t_s, 10 * len(gr.t_sup))
    t_fl = np.linspace(gr.t_s, gr.T, 10 * len(gr.t_fl))
    sup, fl, _ = tr.evaluate(X, t_sup, t_fl)
    F = np.array(sup["grf"])
    imp = np.trapezoid(F, t_sup, axis=1)
    # the contact rules hold at the support nodes but strike (soft landing: the force ramps up from
    # zero there) and take-off; audit them between the first and the last node where they are imposed
    first = 1 if tr.problem.options.soft_landing else 0

    def ruled(t):
        return (t >= gr.t_sup[first] - 1e-12) & (t <= gr.t_sup[-2] + 1e-12)

    inside = ruled(t_sup)
    gc = np.array(sup["g_contact"])[:, inside]
    cop_out_fine = _cop_outside_band(gc, F[1, inside] / W)
    # the same at the reported samples (the result's cop_m): they fall between the support nodes
    on = ruled(gr.t[gr.sample_in_support])
    cop_out_samples = _cop_outside_band(at_samples["g_contact"][:, on], at_samples["grf"][1, on] / W)
    rot = np.array(fl["rot_residual"])
    q = np.array(traj["q"])
    hs = np.array(sup["heights"])
    hf = np.array(fl["heights"])[:, 1:]
    tau = np.array(traj["tau"])       # the subject's (scaled from the NLP's reference body)
    m = tr.subject_sk.total_mass
    return {
        "vertical_impulse_ratio": float(imp[1] / (W * gr.T)),
        "fore_aft_impulse_ratio": float(imp[0] / (W * gr.T)),
        "peak_vertical_grf_bw": float(F[1].max() / W),
        "min_vertical_grf_bw_in_support": float(F[1, :-1].min() / W),
        "max_flight_rotational_residual_bw_m_fine_grid": float(np.abs(rot).max()),
        "min_contact_margin_fine_grid": float(gc.min()),
        # how far (m) the CoP lies outside its band around the rolling contact line (fore-aft
        # cop_band_m, lateral the foot's half width): 0 at the support nodes, where the rule is imposed
        "max_cop_outside_band_m_samples": cop_out_samples,
        "max_cop_outside_band_m_fine_grid": cop_out_fine,
        "min_clearance_m_fine_grid": float(min(hs.min(), hf.min() if hf.size else 0.0)),
        # the swinging foot's lowest point while the other foot is in support (mid-swing; at the support
        # nodes it is held >= options.swing_clearance_m)
        "min_swing_clearance_m_fine_grid": float(hs[:tr.n_swing_points].min()),
        "peak_joint_torque_nm_per_kg": float(np.abs(tau).max() / m),
        "fine_grid_factor": 10,
        "knee_deg": _knee_ranges(tr.sk, q, np.array(traj["contact"]["right"], bool)),
        "dofs_at_bounds": _at_bounds(tr, q),
    }


def _knee_ranges(sk, q, right_support) -> dict:
    """The knee through the stride (deg), from the step's samples ``q``: the right knee over right support
    (the stance range) and the left knee's peak over the step, which is the swing's (the left leg swings
    through the whole step and lands at its end; by symmetry it is the right knee's swing)."""
    kr = np.degrees(q[right_support, sk.index("knee_angle_r")])
    return {"stance_min": float(kr.min()), "stance_max": float(kr.max()),
            "swing_max": float(np.degrees(q[:, sk.index("knee_angle_l")].max()))}


AT_BOUND_TOL_DEG = 0.5
# a CoP this far (m) outside its band at a reported sample is warned of (_warn_gait): half the default
# +-2 cm band, beyond what the compliance of a shoe's sole under the ball could explain
COP_WARN_M = 0.01
# a foot point this far (m) under the ground between the nodes is warned of (_warn_gait): sub-millimetre
# dips (0.3-0.6 mm on the presets and the grid) are far inside what a shoe's sole compresses under load
PENETRATION_WARN_M = 0.001


def _at_bounds(tr, q) -> list:
    """The rotational DOFs that reach a bound the problem imposes (:meth:`Transcription.q_bounds`; within
    ``AT_BOUND_TOL_DEG``) anywhere in the stride (the step and its mirror), with the share of the stride's
    samples there: where the optimum leans on a joint limit or on the pelvis orientation's modelling
    bounds, the bound, not the cost alone, shapes the gait."""
    sk = tr.sk
    lo, hi = tr.q_bounds()
    qq = np.vstack([q, q[1:, sk.mirror_index] * sk.mirror_sign])
    tol = math.radians(AT_BOUND_TOL_DEG)
    out = []
    for i in range(3, sk.nq):
        for side, b, near in (("lower", lo[i], qq[:, i] <= lo[i] + tol), ("upper", hi[i], qq[:, i] >= hi[i] - tol)):
            if near.any():
                out.append({"dof": sk.dof_names[i], "bound": side, "limit_deg": round(float(np.degrees(b)), 6),
                            "fraction_of_stride": float(near.mean())})
    return out
