"""PNG versions of the paper's figures from result dicts (Figs. 14-16): spine angles (one curve per
result, e.g. normal vs backpack), right knee angle, right-foot ground reaction force in body weights."""
from __future__ import annotations

import os

import numpy as np


def plot_results(results: list, out_dir: str) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out_dir, exist_ok=True)
    paths = []

    def label(r):
        q = r["request"]
        return f"{q['model']} {q['speed_mps']} m/s, pack {q['backpack_kg']} kg"

    def stride(r):
        s = r["stride"]
        t = np.array(s["time_s"])
        return t / t[-1] * 100, s

    spine = [n for n in results[0]["model"]["dof_names"] if n.startswith(("lumbar_", "thoracic_"))]
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    for ax, name in zip(axes.ravel(), spine):
        for r in results:
            pct, s = stride(r)
            i = r["model"]["dof_names"].index(name)
            ax.plot(pct, np.degrees(np.array(s["q"])[:, i]), label=label(r))
        ax.set_title(name)
        ax.set_ylabel("deg")
    for ax in axes[-1]:
        ax.set_xlabel("% stride (right strike to right strike)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Spine joint angles (cf. Chung et al. 2007, Fig. 14)")
    fig.tight_layout()
    paths.append(os.path.join(out_dir, "spine_angles.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for r in results:
        pct, s = stride(r)
        i = r["model"]["dof_names"].index("knee_angle_r")
        ax.plot(pct, np.degrees(np.array(s["q"])[:, i]), label=label(r))
    ax.set_xlabel("% stride")
    ax.set_ylabel("knee flexion (deg)")
    ax.set_title("Right knee angle (cf. Fig. 15)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(os.path.join(out_dir, "right_knee.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for r in results:
        pct, s = stride(r)
        bw = r["model"]["total_mass_kg"] * 9.81
        F = np.array(s["grf_n"]["right"]) / bw
        for k, comp in enumerate("xyz"):
            ax.plot(pct, F[:, k], label=f"F{comp} {label(r)}" if len(results) > 1 else f"F{comp}")
    ax.set_xlabel("% stride")
    ax.set_ylabel("body weights")
    ax.set_title("Right-foot ground reaction force (cf. Fig. 16)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(os.path.join(out_dir, "right_grf.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
