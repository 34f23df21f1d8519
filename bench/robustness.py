"""Robustness table: lower26, speeds 2-5 m/s x backpack 0/20 kg x heights 1.60/1.90 m, each from the
default initial guess (cold).  Writes a table into bench/ROBUSTNESS.md, above the earlier ones (newest
first).

    .venv/bin/python bench/robustness.py [--speeds 2 3 4 5] [--packs 0 20] [--heights 1.6 1.9]
"""
from __future__ import annotations

import argparse
import datetime
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one BLAS thread per solve

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from solver.gait import GaitError  # noqa: E402
from solver.problem import RunningProblem  # noqa: E402
from solver.solve import solve  # noqa: E402


def _flight(s: dict) -> str:
    """Where the flight rotational dynamics hold: every sample, or (stage-1 fallback) spread nodes."""
    st = s.get("stages") or []
    if any(w.startswith("flight dynamics hold") for w in s.get("warnings") or []):
        return f"{st[0]['n_flight_dynamics_nodes']} spread nodes (stage 2: {st[-1]['status']})"
    return "every sample" if not st or st[-1].get("n_flight_dynamics_nodes") is None else "spread nodes"


def _knees(c: dict) -> str:
    """checks.knee_deg: the right knee over right support (min-max) | the swing knee's peak, deg."""
    k = c["knee_deg"]
    return f"{k['stance_min']:.1f}-{k['stance_max']:.1f} | {k['swing_max']:.1f}"


def _warnings(s: dict) -> str:
    """solver.warnings, by kind: the stiff-legged swing, the CoP beyond its band, the flight fallback."""
    kinds = [w.split(":")[0] for w in s.get("warnings") or []]
    return ", ".join(kinds) or "none"


def _bounds(c: dict) -> str:
    """checks.dofs_at_bounds, one name per DOF (the stride is symmetric: the left side's names are dropped)."""
    names = [b["dof"] for b in c["dofs_at_bounds"] if not b["dof"].endswith("_l")]
    return ", ".join(dict.fromkeys(names)) or "none"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speeds", nargs="*", type=float, default=[2, 3, 4, 5])
    ap.add_argument("--packs", nargs="*", type=float, default=[0, 20])
    ap.add_argument("--heights", nargs="*", type=float, default=[1.60, 1.90])
    ap.add_argument("--max-wall-time", type=float, default=None, help="per-solve Ipopt wall-time limit (s)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "ROBUSTNESS.md"))
    a = ap.parse_args()
    from bench_solver import cpu_model, yardstick_us   # the host, and a speed yardstick independent of our code
    rows = ["", f"## {datetime.datetime.now().isoformat(timespec='minutes')}: `{' '.join(sys.argv)}`", "",
            f"Host: {os.cpu_count()} cores, {cpu_model()}; yardstick: Pinocchio rnea on lower26 "
            f"{yardstick_us():.2f} us per call; load average at start {os.getloadavg()[0]:.1f}.", "",
            "| speed (m/s) | pack (kg) | height (m) | status | iterations | build+solve (s) | cost | peak GRF (BW) | impulse ratio | flight dynamics | fine-grid flight moment (BW m) | stance knee (deg) | swing knee max (deg) | swing foot's lowest point in support, fine grid (mm) | lowest foot point, fine grid (mm) | CoP beyond its band at the samples (cm) | warnings | on a bound |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in a.speeds:
        for pk in a.packs:
            for h in a.heights:
                try:
                    opts = {"max_wall_time_s": a.max_wall_time} if a.max_wall_time else {}
                    p = RunningProblem(model="lower26", speed_mps=v, backpack_kg=pk, height_m=h, options=opts)
                except (GaitError, ValueError) as e:
                    rows.append(f"| {v} | {pk} | {h} | rejected: {e} |" + " |" * 14)
                    continue
                r = solve(p).data
                s, c = r["solver"], r["checks"]
                # a stiff-legged first optimum was solved again from a shorter path (solver.attempts)
                second = ""
                if s.get("attempts"):
                    first, again = s["attempts"]
                    kept = "second path kept" if again.get("chosen") else f"second path {again.get('objective')}"
                    second = f" (stiff at {first['objective']:.6f}; {kept})"
                rows.append(f"| {v} | {pk} | {h} | {s['status']}{second} | {s['iterations']} | "
                            f"{s['build_time_s'] + s['solve_time_s']:.1f} | {s['objective']:.6f} | "
                            f"{c['peak_vertical_grf_bw']:.2f} | {c['vertical_impulse_ratio']:.4f} | {_flight(s)} | "
                            f"{c['max_flight_rotational_residual_bw_m_fine_grid']:.1e} | {_knees(c)} | "
                            f"{1000 * c['min_swing_clearance_m_fine_grid']:.1f} | "
                            f"{1000 * c['min_clearance_m_fine_grid']:.2f} | "
                            f"{100 * c['max_cop_outside_band_m_samples']:.1f} | {_warnings(s)} | {_bounds(c)} |")
                print(rows[-1], flush=True)
    # newest first: the new section goes above the first earlier one
    old = open(a.out).read() if os.path.exists(a.out) else "# Robustness of the solver (issue 2)\n"
    cut = old.find("\n## ")
    head, tail = (old, "") if cut < 0 else (old[:cut], old[cut:])
    with open(a.out, "w") as f:
        f.write(head.rstrip("\n") + "\n" + "\n".join(rows) + "\n" + tail)


if __name__ == "__main__":
    main()
