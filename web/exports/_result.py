"""Reading a result dict for export: structural checks and the stride as arrays.

The stride (two steps: right stance + flight, then the mirrored left step) is what every export
writes.  The result JSON carries the free (vertical) moment at the CoP only for the first step
(``trajectory.free_moment_nm``); the second step is the mirror image, and a moment is a
pseudo-vector, so the left foot's free moment is the *negated* right one (reflection z -> -z maps a
moment M to -S M, S = diag(1, 1, -1): its y component changes sign).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIDES = ("right", "left")
# The solver applies each foot's ground reaction to the link carrying the calcaneus (the ankle group's
# last row; see solver/ocp.py and tests/conftest.py): the exports apply it to that segment.
FOOT_SEGMENT = {"right": "calcn_r", "left": "calcn_l"}


class ExportError(ValueError):
    """The result cannot be exported; the message names the field or the problem."""


def _get(d, path):
    cur = d
    for key in path.split("."):
        if not isinstance(cur, dict) or key not in cur:
            raise ExportError(f"result has no '{path}'")
        cur = cur[key]
    return cur


def _array(d, path, shape_tail=None, rows=None):
    v = _get(d, path)
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise ExportError(f"result '{path}' is not a numeric array") from None
    if rows is not None and (a.ndim == 0 or a.shape[0] != rows):
        raise ExportError(f"result '{path}' has {a.shape[0] if a.ndim else 0} rows, expected {rows} "
                          f"(one per stride sample)")
    if shape_tail is not None and tuple(a.shape[1:]) != tuple(shape_tail):
        raise ExportError(f"result '{path}' has shape {a.shape}, expected (N, {', '.join(map(str, shape_tail))})")
    if not np.all(np.isfinite(a)):
        raise ExportError(f"result '{path}' contains non-finite values")
    return a


def _points(d, path, rows):
    v = _get(d, path)
    if not isinstance(v, list) or len(v) != rows:
        raise ExportError(f"result '{path}' must be a list of {rows} points or nulls")
    out = np.full((rows, 3), np.nan)
    for k, p in enumerate(v):
        if p is None:
            continue
        try:
            out[k] = np.array(p, dtype=float)
        except (TypeError, ValueError):
            raise ExportError(f"result '{path}[{k}]' is not a 3-vector or null") from None
    return out


@dataclass(frozen=True)
class Stride:
    """The stride of a result as arrays; rows are samples, columns in the model's DOF order."""
    time_s: np.ndarray                 # (N,)
    q: np.ndarray                      # (N, nq) radians / metres
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray                    # (N, nq - 6) actuated DOF, N m
    grf_n: dict                        # side -> (N, 3) world frame
    cop_m: dict                        # side -> (N, 3), NaN where the foot carries no load
    free_moment_nm: dict               # side -> (N,) vertical moment at the CoP
    contact: dict                      # side -> (N,) bool
    dof_names: list
    actuated_dof_names: list

    @property
    def n(self) -> int:
        return len(self.time_s)

    def loaded(self, side: str) -> np.ndarray:
        return ~np.isnan(self.cop_m[side][:, 0])


def check_result(result) -> None:
    """Raise :class:`ExportError` naming the first missing or malformed field an export needs."""
    if not isinstance(result, dict):
        raise ExportError("result must be a JSON object")
    for path in ("model.urdf", "model.dof_names", "model.actuated_dof_names", "model.segments"):
        _get(result, path)
    seg_names = {s.get("name") for s in _get(result, "model.segments") if isinstance(s, dict)}
    for side, name in FOOT_SEGMENT.items():
        if name not in seg_names:
            raise ExportError(f"result 'model.segments' has no {name!r} (the {side} foot, where its ground "
                              f"reaction acts)")
    if not isinstance(_get(result, "model.urdf"), str):
        raise ExportError("result 'model.urdf' must be a string")
    stride(result)
    from ._tree import build_tree  # the kinematic tree: URDF and segments agree
    build_tree(result)


def stride(result: dict) -> Stride:
    names = list(_get(result, "model.dof_names"))
    act = list(_get(result, "model.actuated_dof_names"))
    if act != names[6:]:
        raise ExportError("result 'model.actuated_dof_names' must be 'model.dof_names' without the six global DOF")
    t = _array(result, "stride.time_s")
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise ExportError("result 'stride.time_s' must be an increasing list of at least two times")
    n = len(t)
    q, qd, qdd = (_array(result, f"stride.{k}", (len(names),), n) for k in ("q", "qd", "qdd"))
    tau = _array(result, "stride.tau", (len(act),), n)
    grf = {s: _array(result, f"stride.grf_n.{s}", (3,), n) for s in SIDES}
    cop = {s: _points(result, f"stride.cop_m.{s}", n) for s in SIDES}
    contact = {}
    for s in SIDES:
        c = _get(result, f"stride.contact.{s}")
        if not isinstance(c, list) or len(c) != n:
            raise ExportError(f"result 'stride.contact.{s}' must be a list of {n} booleans")
        contact[s] = np.array(c, dtype=bool)
    try:
        free = {s: _array(result, f"stride.free_moment_nm.{s}", rows=n) for s in SIDES}
    except ExportError:
        free_step = _array(result, "trajectory.free_moment_nm.right")
        m = len(free_step)
        if 2 * m - 1 != n:
            raise ExportError(f"result 'trajectory' has {m} samples; the stride's {n} must be 2 x {m} - 1") from None
        free = {"right": np.concatenate([free_step, np.zeros(m - 1)]),
                "left": np.concatenate([np.zeros(m), -free_step[1:]])}
    return Stride(t, q, qd, qdd, tau, grf, cop, free, contact, names, act)
