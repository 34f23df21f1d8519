"""CSV export: one wide table of the stride, one row per sample, SI units (angles in degrees).

Columns (the unit is the last part of every name)

* ``time_s``
* ``q_<dof>_deg`` for rotations, ``q_<dof>_m`` for translations: every DOF in the model's order
* ``tau_<dof>_Nm``: every actuated DOF (net joint moment)
* per foot (``right``, ``left``): ``grf_<foot>_{x,y,z}_N`` (ground reaction on the foot, world frame:
  x forward, y up, z right), ``cop_<foot>_{x,y,z}_m`` (centre of pressure) and ``free_moment_<foot>_Nm``
  (vertical moment at the CoP).  GRF cells are empty where the foot is not in contact; CoP and free
  moment are empty where the foot carries no load (no CoP exists: at the instant of touchdown, and in
  unconverged results where the normal force in contact is not positive).

Numbers are written with ``repr`` (shortest round-trip form), the header is the only non-numeric row.
"""
from __future__ import annotations

import io

import numpy as np

from ._result import SIDES, stride
from ._tree import build_tree

__all__ = ["to_csv", "columns"]


def columns(result: dict) -> list:
    tree = build_tree(result)
    names = [f"q_{L.name}_{'deg' if L.kind == 'revolute' else 'm'}" for L in tree.links]
    names += [f"tau_{n}_Nm" for n in result["model"]["actuated_dof_names"]]
    for side in SIDES:
        names += [f"grf_{side}_{c}_N" for c in "xyz"] + [f"cop_{side}_{c}_m" for c in "xyz"]
        names += [f"free_moment_{side}_Nm"]
    return ["time_s"] + names


def to_csv(result: dict) -> str:
    tree = build_tree(result)
    st = stride(result)
    rot = np.array([L.kind == "revolute" for L in tree.links])
    q = np.where(rot, np.degrees(st.q), st.q)
    cells = [[st.time_s[:, None], q, st.tau]]
    for side in SIDES:
        c, ld = st.contact[side][:, None], st.loaded(side)[:, None]
        cells.append([np.where(c, st.grf_n[side], np.nan), np.where(ld, st.cop_m[side], np.nan),
                      np.where(ld[:, 0], st.free_moment_nm[side], np.nan)[:, None]])
    table = np.concatenate([a for group in cells for a in group], axis=1)
    out = io.StringIO()
    out.write(",".join(columns(result)) + "\n")
    for row in table:
        out.write(",".join("" if np.isnan(x) else repr(float(x)) for x in row) + "\n")
    return out.getvalue()
