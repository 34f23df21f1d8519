"""Curves beside the scene (uPlot through viser): joint angles, joint torques and ground reaction force
components in body weights over one stride (x: % of stride), with a vertical time cursor, and the
compared job's curves dashed.

The cursor is a series of its own, on its own y scale fixed to [0, 1]: the cursor's x is inserted three
times into the shared x array (uPlot series share x), the cursor series is 0 (the plot's bottom edge)
everywhere but 1 at the middle copy, which draws a vertical line; every curve is interpolated at the
inserted x so that it stays continuous.  (No NaN anywhere: uPlot's auto range does not skip NaN.)

The angle and torque plots show the same chosen joints (a list of DOF names: a group, one DOF, or any
ticked set), each joint in the same colour in both; a chosen DOF without an actuator (the pelvis
orientation) has an angle curve and no torque curve.
"""
from __future__ import annotations

import math

import numpy as np

from .motion import SIDES, Motion

PALETTE = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
           "#7f7f7f", "#bcbd22")
SPINE = ("lumbar_extension", "lumbar_bending", "lumbar_rotation", "thoracic_extension", "thoracic_bending",
         "thoracic_rotation")
GROUPS = {
    "Spine (paper Fig. 14)": SPINE,
    "Hip flexion, knee, ankle (right)": ("hip_flexion_r", "knee_angle_r", "ankle_angle_r"),
    "Hip flexion, knee, ankle (left)": ("hip_flexion_l", "knee_angle_l", "ankle_angle_l"),
    "Hips (both, 3 axes)": ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "hip_flexion_l", "hip_adduction_l",
                            "hip_rotation_l"),
    "Knees": ("knee_angle_r", "knee_angle_l"),
    "Ankles and feet": ("ankle_angle_r", "subtalar_angle_r", "mtp_angle_r", "ankle_angle_l", "subtalar_angle_l",
                        "mtp_angle_l"),
    "Pelvis orientation": ("pelvis_tilt", "pelvis_list", "pelvis_rotation"),
}
FIG14 = "Spine (paper Fig. 14)"
CUSTOM = "(the joints ticked below)"
MAX_JOINTS = len(PALETTE)   # one colour each
TRANSLATIONS = ("pelvis_tx", "pelvis_ty", "pelvis_tz")


def rotational_dofs(motion: Motion) -> list[str]:
    return [d for d in motion.st.dof_names if d not in TRANSLATIONS]


def joint_choices(motion: Motion) -> list[str]:
    """Dropdown entries: the groups whose DOF the model has, then every rotational DOF by name, then the
    entry that stands for a ticked set."""
    names = set(motion.st.dof_names)
    groups = [g for g, dofs in GROUPS.items() if all(d in names for d in dofs)]
    return groups + rotational_dofs(motion) + [CUSTOM]


def selected_dofs(choice: str, motion: Motion) -> list[str]:
    if choice in GROUPS:
        return [d for d in GROUPS[choice] if d in motion.st.dof_names]
    return [choice] if choice in motion.st.dof_names else []


def choice_for(dofs, motion: Motion) -> str:
    """The dropdown entry that names exactly ``dofs`` (a group in any order, or one DOF), else CUSTOM."""
    if dofs:
        for c in joint_choices(motion):
            if c != CUSTOM and set(selected_dofs(c, motion)) == set(dofs):
                return c
    return CUSTOM


def _pct(motion: Motion) -> np.ndarray:
    return 100.0 * motion.t / motion.T


def _with_cursor(x, curves, cursor_pct):
    """Insert the cursor x three times; return (x', [curves'], cursor series)."""
    c = float(min(max(cursor_pct, 0.0), 100.0))
    j = int(np.searchsorted(x, c, side="right"))
    xs = np.concatenate([x[:j], [c, c, c], x[j:]])
    out = []
    for cx, y in curves:
        y = np.nan_to_num(np.asarray(y, float), nan=0.0, posinf=0.0, neginf=0.0)
        if cx is x:
            yc = float(np.interp(c, cx, y))
            out.append(np.concatenate([y[:j], [yc, yc, yc], y[j:]]))
        else:  # another job's curve on its own % grid: resample on xs
            out.append(np.interp(xs, cx, y))
    cur = np.zeros(len(xs))
    cur[j + 1] = 1.0
    return xs, out, cur


def _series(labels_colors, dashed):
    s = [{"label": "% stride"}]
    for (label, color), d in zip(labels_colors, dashed):
        e = {"label": label, "stroke": color, "width": 1.5, "points": {"show": False}}
        if d:
            e["dash"] = [6, 4]
        s.append(e)
    s.append({"label": "now", "stroke": "#222222", "width": 1, "points": {"show": False}, "scale": "cursor"})
    return tuple(s)


def curves(kind: str, motion: Motion, dofs, cursor_pct: float, ghost: Motion | None = None):
    """(data, series, title) for a uPlot of ``kind`` in ``("angles", "torques", "grf")``; ``dofs`` the
    chosen joints (DOF names) of the angle and torque plots."""
    x = _pct(motion)
    entries = []  # (label, color, dashed, x-grid, y)
    jobs = [(motion, False, "")] + ([(ghost, True, " (compare)")] if ghost is not None else [])
    if kind == "grf":
        comps = (("vertical", 1), ("fore-aft", 0), ("lateral", 2))
        for m, dashed, tag in jobs:
            mx = x if m is motion else _pct(m)
            for si, s in enumerate(SIDES):
                for ci, (cname, c) in enumerate(comps):
                    y = m.st.grf_n[s][:, c] / m.bw_n
                    entries.append((f"{s} {cname}{tag}", PALETTE[(si * 3 + ci) % len(PALETTE)], dashed, mx, y))
        title = "Ground reaction force (body weights)"
    else:
        for m, dashed, tag in jobs:
            mx = x if m is motion else _pct(m)
            names = m.st.dof_names
            for k, d in enumerate(dofs):
                if kind == "angles":
                    if d not in names:
                        continue
                    y = np.degrees(m.st.q[:, names.index(d)])
                else:
                    act = m.st.actuated_dof_names
                    if d not in act:
                        continue
                    y = m.st.tau[:, act.index(d)]
                entries.append((f"{d}{tag}", PALETTE[k % len(PALETTE)], dashed, mx, y))
        title = "Joint angles (deg)" if kind == "angles" else "Joint torques (N m)"
    if not entries:
        why = ("(no joint chosen)" if not dofs else "(no actuated DOF in this selection)")
        entries.append((why, "#999999", False, x, np.zeros_like(x)))
    xs, ys, cur = _with_cursor(x, [(e[3], e[4]) for e in entries], cursor_pct)
    data = (xs, *ys, cur)
    series = _series([(e[0], e[1]) for e in entries], [e[2] for e in entries])
    return tuple(np.asarray(d, np.float64) for d in data), series, title


SCALES = {"x": {"time": False}, "cursor": {"auto": False, "range": (0.0, 1.0)}}
AXES = ({"label": "% of stride"}, {})
LEGEND = {"live": False}
