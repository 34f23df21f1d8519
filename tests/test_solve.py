"""solve(): a result always comes back, says how it went, and its samples obey the URDF's physics."""
import json
import math

import numpy as np
import pytest

from runpredict.cli import main as cli_main
from solver.problem import RunningProblem, SolverOptions
from solver.solve import STAGE2_NEAR_BW_M, solve
from conftest import loaded_samples_obeying_the_urdf, result_generalized_forces


@pytest.fixture(scope="module")
def short_run():
    """A deliberately truncated solve (5 Ipopt iterations): a failed solve is a result, not a crash."""
    p = RunningProblem.preset("paper-normal", options=SolverOptions(max_iter=5))
    seen = []
    sol = solve(p, progress=lambda pr: seen.append(pr) and False)
    return p, sol, seen


@pytest.mark.slow
def test_truncated_solve_is_a_marked_result(short_run):
    p, sol, seen = short_run
    d = sol.to_dict()
    assert not sol.success and d["solver"]["success"] is False
    assert d["solver"]["status"] == "Maximum_Iterations_Exceeded"
    assert d["solver"]["iterations"] == 5
    assert [s.iteration for s in seen] == list(range(len(seen))) and len(seen) >= 5
    assert all(math.isfinite(s.objective) for s in seen)
    text = json.dumps(d, allow_nan=False)  # strict JSON: no NaN anywhere
    back = json.loads(text)
    assert RunningProblem.model_validate(back["request"]) == p
    for key in ("request", "gait", "solver", "model", "trajectory", "stride", "checks", "design"):
        assert key in back
    for key in ("success", "status", "iterations", "objective", "max_constraint_violation", "build_time_s",
                "solve_time_s", "versions"):
        assert key in back["solver"]


@pytest.mark.slow
def test_gait_audit_reads_the_stride(short_run):
    """checks.knee_deg and checks.dofs_at_bounds, recomputed from the result's stride (two steps, the
    second the mirror of the first, built by another route) and the model's joint limits."""
    _, sol, _ = short_run
    d = sol.to_dict()
    s, m, c = d["stride"], d["model"], d["checks"]
    q = np.degrees(np.array(s["q"]))
    names = m["dof_names"]
    n1 = len(d["trajectory"]["time_s"])
    stance = np.array(s["contact"]["right"][:n1])
    kr = q[:, names.index("knee_angle_r")]
    assert c["knee_deg"]["stance_min"] == pytest.approx(kr[:n1][stance].min(), abs=1e-9)
    assert c["knee_deg"]["stance_max"] == pytest.approx(kr[:n1][stance].max(), abs=1e-9)
    # the second step is the right leg's swing (it lands at the stride's end)
    assert c["knee_deg"]["swing_max"] == pytest.approx(kr[n1 - 1:].max(), abs=1e-9)
    listed = {(b["dof"], b["bound"]): b for b in c["dofs_at_bounds"]}
    for i, nm in enumerate(names[3:], start=3):
        lo, hi = np.degrees(m["joint_limits_rad"][nm])
        for side, near in (("lower", q[:, i] <= lo + 0.5), ("upper", q[:, i] >= hi - 0.5)):
            if near.any():
                b = listed.pop((nm, side))
                assert b["fraction_of_stride"] == pytest.approx(near.mean())
                assert b["limit_deg"] == pytest.approx(lo if side == "lower" else hi, abs=1e-6)
    assert not listed, listed


def test_gait_audit_finds_a_bound_and_warns_of_a_stiff_swing_and_a_stray_cop():
    """_at_bounds on a made-up stride that sits on the pelvis list's bound for known samples (and whose
    mirror sits on the other one); _warn_gait's lines when the swing knee flexes less than the stance knee,
    when the CoP strays from its band and when a foot point goes into the ground between the nodes."""
    from solver.ocp import Transcription
    from solver.solve import COP_WARN_M, PENETRATION_WARN_M, Solution, _at_bounds, _warn_gait
    p = RunningProblem.preset("paper-normal")
    tr = Transcription(p)
    lo, hi = tr.q_bounds()
    i = tr.sk.index("pelvis_list")
    q = np.tile((lo + hi) / 2, (51, 1))     # every DOF mid-range (left and right limits are alike) ...
    q[10:20, i] = hi[i]                     # ... but 10 of the stride's 101 samples at +20 deg list
    q[30, i] = hi[i] - np.radians(1.0)      # and one 1 deg short of it (not on it)
    at = _at_bounds(tr, q)
    assert [(b["dof"], b["bound"]) for b in at] == [("pelvis_list", "lower"), ("pelvis_list", "upper")]
    assert all(b["fraction_of_stride"] == pytest.approx(10 / 101) for b in at)
    assert at[1]["limit_deg"] == pytest.approx(20.0)

    def sol(stance, swing, cop=0.0, low=-0.0005):
        return Solution(p, True, "Solve_Succeeded", 1, 0.0, 0.0, 0.0, 0.0, {
            "solver": {}, "checks": {"knee_deg": {"stance_min": 20.0, "stance_max": stance, "swing_max": swing},
                                     "max_cop_outside_band_m_samples": cop, "min_clearance_m_fine_grid": low}})
    w = _warn_gait(sol(45.0, 40.0)).data["solver"]["warnings"]
    assert len(w) == 1 and w[0].startswith("stiff-legged swing: the swing knee flexes to 40 deg")
    assert "warnings" not in _warn_gait(sol(45.0, 70.0)).data["solver"]
    failed = sol(45.0, 40.0, cop=0.05)
    failed.success = False      # an unconverged iterate is no gait to judge
    assert "warnings" not in _warn_gait(failed).data["solver"]
    # the CoP beyond its band by more than COP_WARN_M (1 cm) at a reported sample: said, with the amount
    assert "warnings" not in _warn_gait(sol(45.0, 70.0, cop=COP_WARN_M * 0.99)).data["solver"]
    w = _warn_gait(sol(45.0, 70.0, cop=0.0304)).data["solver"]["warnings"]
    assert len(w) == 1 and w[0].startswith("CoP outside its band: up to 3.0 cm beyond +-2 cm")
    assert "the 22 support nodes" in w[0]
    assert len(_warn_gait(sol(45.0, 40.0, cop=0.02)).data["solver"]["warnings"]) == 2
    # a foot point more than PENETRATION_WARN_M (1 mm) under the ground between the nodes: said, with the depth
    assert "warnings" not in _warn_gait(sol(45.0, 70.0, low=-PENETRATION_WARN_M * 0.99)).data["solver"]
    w = _warn_gait(sol(45.0, 70.0, low=-0.0023)).data["solver"]["warnings"]
    assert len(w) == 1 and w[0].startswith("a foot point goes 2.3 mm into the ground between the nodes")


@pytest.mark.slow
def test_trajectory_layout(short_run):
    p, sol, _ = short_run
    d = sol.to_dict()
    tr, g, m = d["trajectory"], d["gait"], d["model"]
    t = np.array(tr["time_s"])
    assert len(t) >= 51 and t[0] == 0 and abs(t[-1] - g["step_time_s"]) < 1e-12
    assert np.allclose(np.diff(t), t[1] - t[0])
    n, na = len(m["dof_names"]), len(m["actuated_dof_names"])
    assert np.array(tr["q"]).shape == (len(t), n) and np.array(tr["tau"]).shape == (len(t), na)
    assert abs(g["support_time_s"] + g["flight_time_s"] - g["step_time_s"]) < 1e-12
    assert abs(m["total_mass_kg"] - (p.mass_kg + p.backpack_kg)) < 1e-9
    contact = np.array(tr["contact"]["right"])
    assert contact[0] and not contact[-1]
    # flight samples carry no ground force and no CoP
    fl = ~contact
    assert np.all(np.array(tr["grf_n"]["right"])[fl] == 0)
    assert all(tr["cop_m"]["right"][i] is None for i in np.where(fl)[0])
    s = d["stride"]
    assert len(s["time_s"]) == 2 * len(t) - 1


@pytest.mark.slow
def test_support_samples_obey_the_urdf_equations_of_motion(short_run):
    """Whatever the iterate, in support q, qd, qdd, tau and the reported GRF/CoP/free moment satisfy the
    exported URDF's dynamics (Pinocchio rnea with the GRF applied to the right calcaneus)."""
    _, sol, _ = short_run
    d = sol.to_dict()
    tau = np.array(d["trajectory"]["tau"])
    W = d["model"]["total_mass_kg"] * 9.81
    checked = 0
    for k, loaded, gen in result_generalized_forces(d):
        if not loaded:
            continue
        assert np.max(np.abs(gen[:6])) < 1e-7 * W
        assert np.allclose(gen[6:], tau[k], atol=1e-7 * W)
        checked += 1
    assert checked >= 10


@pytest.mark.slow
def test_cancel_from_the_callback():
    p = RunningProblem.preset("paper-normal", options=SolverOptions(max_iter=50))
    sol = solve(p, progress=lambda pr: pr.iteration >= 2)
    assert sol.status == "User_Requested_Stop" and not sol.success


@pytest.mark.slow
def test_second_stage_start_is_measured_where_ipopt_starts(linear_spring_solve):
    """The flight continuation's second stage chooses how Ipopt's multipliers start from how far the
    first stage's optimum is from the every-sample problem (``solver.solve.STAGE2_NEAR_BW_M``).  That
    distance, computed from the NLP's constraints before Ipopt runs, is the primal infeasibility Ipopt
    itself reports at the stage's iteration 0; and paper-normal's start (a 2 m/s flight) is a near one."""
    # linear springs: the flight continuation alone (solved once per session, with every progress report;
    # tests/test_converged.py compares the strain-limited springs with the same solve)
    sol, seen = linear_spring_solve("paper-normal")
    assert sol.status == "Solve_Succeeded", sol.status
    st1, st2 = sol.data["solver"]["stages"]
    first = [pr for pr in seen if pr.iteration == st1["iterations"] + 1]
    assert len(first) == 1
    assert first[0].inf_pr == pytest.approx(st2["start_max_violation"], rel=1e-9, abs=1e-12)
    assert 0 < st2["start_max_violation"] <= STAGE2_NEAR_BW_M
    assert st2["bound_mult_init_method"] == "mu-based" and st2["mu_init"] == 1e-3


@pytest.mark.parametrize("argv, field", [
    (["--speed-mps", "12"], "speed_mps"),
    (["--height-m", "0.5"], "height_m"),
    (["--mass-kg", "nan"], "mass_kg"),
    (["--backpack-kg", "-3"], "backpack_kg"),
    (["--speed-mps", "2", "--flight-time-s", "0.5"], "support_time_s"),  # flight leaves too short a support
    (["--n-samples", "1000000"], "n_samples"),
    (["--swing-clearance-m", "0.2"], "swing_clearance_m"),   # at most 5 cm
    (["--n-ctrl-support", "30", "--n-support-nodes", "20"], "n_support_nodes"),  # fewer than the 28 knots
])
def test_cli_rejects_bad_input_naming_the_field(argv, field, capsys, tmp_path):
    code = cli_main(["solve", *argv, "--out", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert field in err
    assert not (tmp_path / "r.json").exists()


@pytest.mark.slow
def test_a_stiff_legged_swing_is_solved_again_from_a_shorter_path_and_the_cheaper_optimum_kept(monkeypatch):
    """solver.solve._second_path_if_stiff, on a coarse paper-normal (6 / 5 control points, 9 support
    nodes) whose gait is declared stiff-legged: the problem is solved a second time from a path of
    STIFF_SWING_PATH_MAX_ITER iterations, solver.attempts reports both solves, the result is the converged
    one of lower cost (its own stages), and iterations and times count both solves."""
    from solver import solve as solve_mod
    monkeypatch.setattr(solve_mod, "_stiff_swing", lambda sol: True)
    p = RunningProblem.preset("paper-normal", options=SolverOptions(n_ctrl_support=6, n_ctrl_flight=5,
                                                                    n_support_nodes=9))
    seen = []
    sol = solve(p, progress=lambda pr: seen.append(pr.iteration) and False)
    d = sol.to_dict()
    sv = d["solver"]
    a = sv["attempts"]
    assert [x["path_max_iter"] for x in a] == [solve_mod.SPRING_PATH_MAX_ITER, solve_mod.STIFF_SWING_PATH_MAX_ITER]
    assert all(x["status"] == "Solve_Succeeded" for x in a) and sol.success
    assert [x["chosen"] for x in a].count(True) == 1
    chosen = next(x for x in a if x["chosen"])
    assert chosen["objective"] == min(x["objective"] for x in a) == sv["objective"] == sol.objective
    assert sv["stages"][0]["path_max_iter"] == chosen["path_max_iter"]
    assert sv["iterations"] == sol.iterations == sum(x["iterations"] for x in a)
    assert seen == sorted(seen) and len(set(seen)) == len(seen)    # one iteration count through both solves
    assert RunningProblem.model_validate(d["request"]) == p
    for key in ("gait", "trajectory", "stride", "checks", "design"):
        assert key in d


@pytest.mark.slow
def test_two_runners_who_differ_only_in_mass_run_the_same_gait_with_torques_in_proportion():
    """Dynamic similarity: with the same height, sex and pack-to-body mass ratio, every mass and inertia
    of the model, every spring (per kg) and the ground force scale with the body mass, and the cost and
    constraints are in body weights, so the optimal gait is the same and the torques and forces scale
    with the mass.  Both are solved for the reference body (solver.ocp.MASS_REF_KG) and scaled: measured
    on this coarse paper-normal solved at each runner's own mass, 60 and 90 kg reached optima 7 % apart.
    Pinocchio on the heavier runner's own URDF checks that the scaled torques and forces are his."""
    opts = SolverOptions(n_ctrl_support=6, n_ctrl_flight=5, n_support_nodes=9)
    light, heavy = (solve(RunningProblem.preset("paper-normal", mass_kg=m, backpack_kg=m / 10, options=opts)).to_dict()
                    for m in (60.0, 90.0))
    for d in (light, heavy):
        assert d["solver"]["status"] == "Solve_Succeeded", d["solver"]["status"]
    assert heavy["model"]["subject"]["mass_kg"] == 90.0 and heavy["model"]["subject"]["backpack_kg"] == 9.0
    assert heavy["model"]["total_mass_kg"] == pytest.approx(1.5 * light["model"]["total_mass_kg"], rel=1e-12)
    assert heavy["solver"]["iterations"] == light["solver"]["iterations"]
    assert heavy["solver"]["objective"] == pytest.approx(light["solver"]["objective"], rel=1e-12)
    a, b = light["trajectory"], heavy["trajectory"]
    np.testing.assert_allclose(b["q"], a["q"], rtol=0, atol=1e-12)
    tau_scale = np.abs(np.array(b["tau"])).max()
    np.testing.assert_allclose(b["tau"], 1.5 * np.array(a["tau"]), rtol=0, atol=1e-12 * tau_scale)
    np.testing.assert_allclose(b["grf_n"]["right"], 1.5 * np.array(a["grf_n"]["right"]), rtol=0,
                               atol=1e-12 * 9.81 * heavy["model"]["total_mass_kg"])
    assert heavy["checks"]["peak_joint_torque_nm_per_kg"] == pytest.approx(
        light["checks"]["peak_joint_torque_nm_per_kg"], rel=1e-12)
    assert loaded_samples_obeying_the_urdf(heavy) >= 10


@pytest.mark.slow
def test_a_second_stage_that_stalls_with_the_mu_based_start_is_run_again_with_ipopts_own(monkeypatch):
    """solver.solve.SPRING_STAGE2_START_MAX_ITER: a spring-continuation second stage that has not
    converged within its iterations (here 3, so that it cannot) is run again from the same path iterate
    with Ipopt's constant bound-multiplier start and the rest of the budget; solver.stages reports the
    three solves, the result is the last one's, and the iterations count all three, in one sequence."""
    from solver import solve as solve_mod
    monkeypatch.setattr(solve_mod, "SPRING_STAGE2_START_MAX_ITER", 3)
    p = RunningProblem.preset("paper-normal", options=SolverOptions(n_ctrl_support=6, n_ctrl_flight=5,
                                                                    n_support_nodes=9))
    seen = []
    sol = solve(p, progress=lambda pr: seen.append(pr.iteration) and False)
    sv = sol.to_dict()["solver"]
    path, stalled, again = sv["stages"]
    assert path["stance_spring_limits_deg"] is None
    assert (stalled["status"], stalled["iterations"]) == ("Maximum_Iterations_Exceeded", 3)
    assert (stalled["bound_mult_init_method"], stalled["mu_init"]) == ("mu-based", 1e-3)
    assert (again["bound_mult_init_method"], again["mu_init"]) == ("constant", None)
    assert again["status"] == "Solve_Succeeded" and sol.success and sv["max_constraint_violation"] <= 1e-6
    assert sv["objective"] == again["objective"]
    assert sv["iterations"] == path["iterations"] + 3 + again["iterations"]
    assert seen == sorted(seen) and len(set(seen)) == len(seen)
