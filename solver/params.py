"""The body's numbers as symbols: one compiled NLP code per model, for every subject.

:func:`parametric_skeleton` returns a copy of a :class:`~solver.model.Skeleton` (and its feet) whose
subject-dependent numbers -- the translations of the links' constant transforms (segment lengths and
offsets), masses, centres of mass, inertia tensors, anchor points and the feet's contact geometry -- are
CasADi SX symbols, together with the vector of those symbols and their values for this subject.  The
node functions of the NLP built from it take that vector as an input (a constant of the solve), so the
code of their derivatives, and therefore its compiled form (:mod:`solver.compiled`), is the same for a
1.60 m woman and a 1.90 m man with a backpack.

What stays numeric: the rotations of the constant transforms (the joint axes of the model, the same for
every subject), massless links' zero mass properties, and zero translations (an offset that is zero for
this subject stays out of the code; a subject with a non-zero one would get other code, and another cache
entry, never wrong code).  ``tests/test_compiled.py`` checks that heights, masses, both sexes and a
backpack share one key.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from .model import Skeleton

__all__ = ["Params", "parametric_skeleton", "rigid_inverse"]


class Params:
    """Creates named SX symbols for non-zero numbers and keeps their values."""

    def __init__(self):
        self.syms: list = []
        self.values: list = []

    def scalar(self, v, name="p", keep_zero=False):
        v = float(v)
        if v == 0.0 and not keep_zero:
            return 0.0
        s = ca.SX.sym(f"{name}_{len(self.syms)}")
        self.syms.append(s)
        self.values.append(v)
        return s

    def array(self, a, name="p", keep_zeros=False):
        a = np.asarray(a, float)
        out = ca.SX.zeros(*(a.shape if a.ndim == 2 else (a.size, 1)))
        flat = a.reshape(out.shape, order="C")
        for i in range(out.shape[0]):
            for j in range(out.shape[1]):
                v = self.scalar(flat[i, j], name, keep_zeros)
                if not (isinstance(v, float) and v == 0.0):
                    out[i, j] = v
        return out

    def symmetric(self, a, name="I", keep_zeros=False):
        """A symmetric 3x3 matrix with one symbol per distinct non-zero entry (every entry: keep_zeros)."""
        a = np.asarray(a, float)
        out = ca.SX.zeros(3, 3)
        for i in range(3):
            for j in range(i, 3):
                v = self.scalar(a[i, j], name, keep_zeros)
                if not (isinstance(v, float) and v == 0.0):
                    out[i, j] = v
                    out[j, i] = v
        return out

    @property
    def vector(self) -> ca.SX:
        return ca.vertcat(*self.syms) if self.syms else ca.SX(0, 1)

    @property
    def numeric(self) -> np.ndarray:
        return np.array(self.values, float)


def _transform(P: Params, X, name):
    """A rigid 4x4 transform: numeric rotation (the model's axes), symbolic translation."""
    X = np.asarray(X, float)
    out = ca.SX(ca.DM(X))
    for r in range(3):
        out[r, 3] = P.scalar(X[r, 3], name)
    return out


def rigid_inverse(X):
    """Inverse of a rigid 4x4 transform (numeric or CasADi)."""
    if isinstance(X, np.ndarray):
        return np.linalg.inv(X)
    R, p = X[:3, :3], X[:3, 3]
    return ca.vertcat(ca.horzcat(R.T, -ca.mtimes(R.T, p)), ca.DM([[0, 0, 0, 1]]))


def parametric_skeleton(sk: Skeleton) -> tuple[Skeleton, Params]:
    """``(skeleton with symbolic numbers, its Params)``; see the module docstring.  The feet (contact
    geometry) and anchors are parametric too; the segments (reporting, drawing) are left numeric."""
    P = Params()
    # a body with mass: its whole COM and inertia tensor (an off-diagonal product of inertia or a COM
    # coordinate that happens to be zero for one subject, e.g. the thorax's without arms' asymmetry, is not
    # zero for another)
    links = tuple(dataclasses.replace(L, X_origin=_transform(P, L.X_origin, "x"), mass=P.scalar(L.mass, "m"),
                                      com=P.array(L.com, "c", L.mass > 0),
                                      inertia=P.symmetric(L.inertia, "I", L.mass > 0))
                  for L in sk.links)
    feet = {}
    for side, f in sk.feet.items():
        feet[side] = dataclasses.replace(
            f, X_link_seg=_transform(P, f.X_link_seg, "foot"), X_toes_link_seg=_transform(P, f.X_toes_link_seg, "toes"),
            ankle_height=P.scalar(f.ankle_height, "ankle"), heel_x=P.scalar(f.heel_x, "heel"),
            ball_x=P.scalar(f.ball_x, "ball"), toe_tip=P.array(f.toe_tip, "tip"),
            half_width_heel=P.scalar(f.half_width_heel, "wh"), half_width_ball=P.scalar(f.half_width_ball, "wb"))
    anchors = {k: (l, P.array(p, "a")) for k, (l, p) in sk.anchors.items()}
    psk = dataclasses.replace(sk, links=links, feet=feet, anchors=anchors)
    return psk, P
