"""Solver benchmarks; writes bench/RESULTS.md (never asserted in tests).

    .venv/bin/python bench/bench_solver.py                 # inverse dynamics + all presets, median of 3
    .venv/bin/python bench/bench_solver.py --only-id       # inverse dynamics vs Pinocchio only
    .venv/bin/python bench/bench_solver.py --presets paper-normal --repeat 1

Inverse dynamics: our RNEA as a CasADi Function (interpreted SX virtual machine, and C-compiled with
``jit``) against Pinocchio's ``rnea`` on the exported URDF, same random states, time per call.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one BLAS thread per solve

import casadi as ca
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from solver.dynamics import inverse_dynamics  # noqa: E402
from solver.model import build_skeleton  # noqa: E402
from solver.urdf import to_urdf  # noqa: E402


def bench_id(model: str, n_calls: int = 2000):
    import pinocchio as pin

    sk = build_skeleton(model)
    n = sk.nq
    q, qd, qdd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    tau, _, _ = inverse_dynamics(sk, q, qd, qdd)
    f_vm = ca.Function("id", [q, qd, qdd], [tau])
    f_jit = ca.Function("id_jit", [q, qd, qdd], [tau], {"jit": True, "compiler": "shell",
                                                          "jit_options": {"flags": ["-O2"]}})
    m = pin.buildModelFromXML(to_urdf(sk))
    m.gravity.linear = np.array([0, -9.81, 0])
    d = m.createData()
    perm = [sk.dof_names.index(nm) for nm in list(m.names)[1:]]
    rng = np.random.default_rng(1)
    states = [(rng.uniform(-1, 1, n), rng.normal(size=n), rng.normal(size=n)) for _ in range(n_calls)]
    pstates = [(a[perm], b[perm], c[perm]) for a, b, c in states]

    def timed(fn, data):
        fn(*data[0])
        t = time.perf_counter()
        for s in data:
            fn(*s)
        return (time.perf_counter() - t) / len(data)

    # per-call cost of the compiled code without Python-call overhead: map over all states at once
    Q = np.array([s[0] for s in states]).T
    V = np.array([s[1] for s in states]).T
    A = np.array([s[2] for s in states]).T
    f_map = f_jit.map(n_calls)
    f_map(Q, V, A)
    t = time.perf_counter()
    f_map(Q, V, A)
    t_map = (time.perf_counter() - t) / n_calls
    t_pin = timed(lambda a, b, c: pin.rnea(m, d, a, b, c), pstates)
    return {"model": model, "nq": n, "instructions": f_vm.n_instructions(), "casadi_vm_us": 1e6 * timed(f_vm, states),
            "casadi_jit_us": 1e6 * timed(f_jit, states), "casadi_jit_mapped_us": 1e6 * t_map,
            "pinocchio_us": 1e6 * t_pin}


def cpu_model() -> str:
    """The processor's name and clock as the kernel reports them (machines of one kind differ)."""
    try:
        info = open("/proc/cpuinfo").read().splitlines()
    except OSError:
        return platform.processor() or "unknown processor"
    get = lambda key: next((ln.split(":", 1)[1].strip() for ln in info if ln.startswith(key)), "?")  # noqa: E731
    return f"{get('model name')}, {float(get('cpu MHz')):.0f} MHz" if get("cpu MHz") != "?" else get("model name")


def yardstick_us(n_calls: int = 4000) -> float:
    """Machine-speed yardstick independent of this project's code: Pinocchio's ``rnea`` on the exported
    lower26 URDF, microseconds per call (median of 5 passes over random states).  Solve times of two
    machines of the same kind compare only through it: measured 5.5 us on 2026-12-12's machine and
    9.8 us on 2026-12-20's, whose solves took 2.4x as long as 2026-12-19's (bench/RESULTS.md)."""
    import pinocchio as pin

    sk = build_skeleton("lower26")
    m = pin.buildModelFromXML(to_urdf(sk))
    d = m.createData()
    rng = np.random.default_rng(2)
    n = m.nq
    states = [(rng.uniform(-1, 1, n), rng.normal(size=n), rng.normal(size=n)) for _ in range(n_calls)]
    passes = []
    for _ in range(5):
        t = time.perf_counter()
        for a, b, c in states:
            pin.rnea(m, d, a, b, c)
        passes.append((time.perf_counter() - t) / n_calls)
    return 1e6 * statistics.median(passes)


def bench_preset(name: str, repeat: int, threads: int = 1, compiled: str = "cached"):
    """Medians of ``repeat`` solves.  With ``compiled`` 'cached' the node derivatives are compiled first
    if the cache (solver.compiled) does not hold them; that one-time compilation is timed apart."""
    from solver.ocp import Transcription
    from solver.problem import RunningProblem, SolverOptions
    from solver.solve import solve

    compile_s = None
    if compiled == "cached":
        tr = Transcription(RunningProblem.preset(name, options=SolverOptions(threads=threads)))
        tr.build()
        if not tr.compiled_used:
            t0 = time.perf_counter()
            Transcription(RunningProblem.preset(name, options=SolverOptions(threads=threads,
                                                                          compiled="compile"))).build()
            compile_s = time.perf_counter() - t0
            print(f"  {name}: compiled the node derivatives in {compile_s:.0f} s", flush=True)
    runs = []
    for _ in range(repeat):
        sol = solve(RunningProblem.preset(name, options=SolverOptions(threads=threads, compiled=compiled)))
        assert sol.data["solver"]["compiled"]["used"] == (compiled == "cached")
        s = sol.data["solver"]
        runs.append((s["build_time_s"], s["solve_time_s"], s["iterations"], s["status"],
                     sol.data["checks"]["peak_vertical_grf_bw"], s["max_constraint_violation"]))
        print(f"  {name}: build {runs[-1][0]:.1f} s, Ipopt {runs[-1][1]:.1f} s, {runs[-1][2]} iterations, "
              f"{runs[-1][3]}", flush=True)
    return {"preset": name, "build_s": statistics.median(r[0] for r in runs),
            "solve_s": statistics.median(r[1] for r in runs),
            "total_s": statistics.median(r[0] + r[1] for r in runs), "iterations": [r[2] for r in runs],
            "status": [r[3] for r in runs], "peak_grf_bw": [round(r[4], 2) for r in runs],
            "max_violation": max(r[5] for r in runs), "compile_s": compile_s}


def bench_derivatives(name: str, n_eval: int = 5):
    """Per-evaluation time of the NLP's Jacobian and Lagrangian Hessian: node by node (solver.nodal,
    what solve() uses) against CasADi's automatic derivatives of the same NLP (nlpsol's own)."""
    from solver.ocp import Transcription
    from solver.problem import RunningProblem

    tr = Transcription(RunningProblem.preset(name))
    t = time.perf_counter()
    nlp, lbx, ubx, lbg, ubg, names, d = tr.build()
    t_build = time.perf_counter() - t
    x = tr.lift(tr.initial_guess())
    rng = np.random.default_rng(0)
    lam = rng.standard_normal(len(lbg))
    quiet = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}
    t = time.perf_counter()
    auto = ca.nlpsol("auto", "ipopt", nlp, quiet)
    jac_auto, hess_auto = auto.get_function("nlp_jac_g"), auto.get_function("nlp_hess_l")
    t_auto_build = time.perf_counter() - t

    def per_call(fn, *args):
        fn(*args)
        t0 = time.perf_counter()
        for _ in range(n_eval):
            fn(*args)
        return (time.perf_counter() - t0) / n_eval

    return {"preset": name, "nx": len(x), "ng": len(lbg), "build_s": t_build, "auto_build_s": t_auto_build,
            "jac_nodal_s": per_call(d["jac_g"], x, []), "jac_auto_s": per_call(jac_auto, x, []),
            "hess_nodal_s": per_call(d["hess_lag"], x, [], 1.0, lam),
            "hess_auto_s": per_call(hess_auto, x, [], 1.0, lam)}


def _replace_section(path, key, lines):
    """Rewrite the block between <!-- BEGIN key --> and <!-- END key --> of RESULTS.md (append if new)."""
    text = open(path).read() if os.path.exists(path) else "# Benchmark results\n"
    begin, end = f"<!-- BEGIN {key} -->", f"<!-- END {key} -->"
    block = "\n".join([begin] + lines + [end])
    if begin in text and end in text:
        text = text[:text.index(begin)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    with open(path, "w") as f:
        f.write(text)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", nargs="*", default=["paper-normal", "paper-backpack", "paper-fullbody"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only-id", action="store_true")
    ap.add_argument("--only-derivatives", action="store_true")
    ap.add_argument("--only-solves", action="store_true")
    ap.add_argument("--threads", type=int, default=1, help="SolverOptions.threads (node functions in parallel)")
    ap.add_argument("--compiled", choices=["cached", "never"], default="cached",
                    help="node derivatives compiled (from the cache, compiled first once if missing) or in "
                         "CasADi's virtual machine")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "RESULTS.md"))
    a = ap.parse_args()
    head = (f"Measured {datetime.datetime.now().isoformat(timespec='minutes')} on {platform.node()} "
            f"({os.cpu_count()} cores, {cpu_model()}; yardstick: Pinocchio rnea on lower26 "
            f"{yardstick_us():.2f} us per call), Python {platform.python_version()}, casadi {ca.__version__}, load "
            f"average at start {os.getloadavg()[0]:.1f}. Command: "
            f"`{' '.join(['.venv/bin/python', 'bench/bench_solver.py'] + sys.argv[1:])}`")
    if a.only_derivatives:
        lines = ["## NLP derivatives, time per evaluation (initial guess, random multipliers)", "", head, "",
                 "| preset | variables | constraints | build, nodal (s) | Jacobian nodal (s) | Jacobian CasADi auto (s) "
                 "| Hessian nodal (s) | Hessian CasADi auto (s) | Hessian speed-up |", "|---|---|---|---|---|---|---|---|---|"]
        for p in ("paper-normal", "paper-fullbody"):
            r = bench_derivatives(p)
            lines.append(f"| {p} | {r['nx']} | {r['ng']} | {r['build_s']:.1f} | {r['jac_nodal_s']:.3f} | "
                         f"{r['jac_auto_s']:.3f} | {r['hess_nodal_s']:.3f} | {r['hess_auto_s']:.3f} | "
                         f"{r['hess_auto_s'] / r['hess_nodal_s']:.1f}x |")
            print(lines[-1], flush=True)
        _replace_section(a.out, "derivatives", lines)
        return
    if not a.only_solves:
        lines = ["## Inverse dynamics, time per call", "", head, "",
                 "| model | DOF | SX instructions | CasADi VM (us) | CasADi jit (us) | jit, mapped (us) | Pinocchio rnea (us) | mapped jit / Pinocchio |",
                 "|---|---|---|---|---|---|---|---|"]
        for model in ("lower26", "full55"):
            r = bench_id(model)
            lines.append(f"| {model} | {r['nq']} | {r['instructions']} | {r['casadi_vm_us']:.1f} | {r['casadi_jit_us']:.1f} "
                         f"| {r['casadi_jit_mapped_us']:.2f} | {r['pinocchio_us']:.2f} | "
                         f"{r['casadi_jit_mapped_us'] / r['pinocchio_us']:.2f} |")
            print(lines[-1], flush=True)
        lines += ["", "Per-call Python overhead dominates the unmapped CasADi columns; inside the NLP the node "
                  "functions are called through `map`, which the mapped column measures."]
        _replace_section(a.out, "inverse-dynamics", lines)
    if not a.only_id:
        how = ("node derivatives compiled, from the cache (solver.compiled)" if a.compiled == "cached"
               else "node derivatives in CasADi's virtual machine (compiled='never')")
        lines = [f"## Solves (median of {a.repeat}; {how}; build = NLP construction, initial guess and Ipopt "
                 "set-up)", "", head, "", "Targets: lower26 < 10 s, full55 < 60 s (build + solve, compiled code "
                 "cached). *compile* is the one-time compilation when the cache did not hold the preset's code "
                 "(blank: it did).", "",
                 "| preset | build (s) | Ipopt (s) | total (s) | iterations | status | max violation | peak vertical GRF (BW) | compile, once (s) |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for p in a.presets:
            r = bench_preset(p, a.repeat, a.threads, a.compiled)
            cs = "" if r["compile_s"] is None else f"{r['compile_s']:.0f}"
            lines.append(f"| {p} | {r['build_s']:.1f} | {r['solve_s']:.1f} | {r['total_s']:.1f} | {r['iterations']} | "
                         f"{', '.join(sorted(set(r['status'])))} | {r['max_violation']:.1e} | {r['peak_grf_bw']} | {cs} |")
            print(lines[-1], flush=True)
        suffix = "" if a.compiled == "cached" else "-vm"
        _replace_section(a.out, f"solves-{'+'.join(a.presets)}-threads{a.threads}{suffix}", lines)


if __name__ == "__main__":
    main()
