"""What the playback draws, as plain numpy: a result's stride repeated over several strides, posed by
forward kinematics of the result's own model (``web.exports._tree``: the URDF and segments stored in
the result; the solver is not imported), with shapes sized from the model.

World frame (the solver's): x forward, y up, z right; metres, seconds.

Strides
    ``stride`` in the result is two steps (the right step, then the same step mirrored onto the left
    foot), so alternate steps are mirrored by construction; its last sample is the first sample of
    the next stride moved forward by ``D = q_pelvis_tx[-1] - q_pelvis_tx[0]``.  Stride ``k`` (0-based)
    is the stride shifted by ``k D`` along x.  Time ``t`` in ``[0, n T]`` (``T`` the stride time) maps
    to stride ``k = floor(t / T)`` and in-stride time ``t - k T``; q is interpolated linearly between
    samples and posed exactly (FK), the ground reaction and contact use the sample at or before ``t``.

Shapes
    Every anatomical segment is a solid ellipsoid from its origin to its tip (``tip_m``), its radius
    that of a cylinder of the segment's mass and length at 1000 kg/m3 (so a thigh is thicker than a
    shank, by mass); the backpack is a box of its stated length.  Footprints are flat ellipses where
    the foot is at mid-stance.

Ground reaction
    Arrows start at the centre of pressure and have length ``BW_ARROW_M`` per body weight (subject
    mass x 9.81, backpack excluded), drawn only where a foot is in contact and carries load.  In an
    unconverged iterate the CoP can lie metres from the foot: samples whose CoP is farther than
    ``COP_MAX_OFF_FOOT_M`` from the loaded foot are not drawn (and counted in ``cop_off_foot``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from web.exports._result import stride as read_stride
from web.exports._tree import build_tree

G = 9.81
DENSITY = 1000.0            # kg/m3, for segment radii
BW_ARROW_M = 0.5            # arrow length per body weight
COP_MAX_OFF_FOOT_M = 0.4
SIDES = ("right", "left")
FOOT_SEGMENTS = {"right": ("calcn_r", "toes_r"), "left": ("calcn_l", "toes_l")}

COLOR_RIGHT = (214, 84, 70)
COLOR_LEFT = (60, 120, 205)
COLOR_TRUNK = (196, 178, 150)
COLOR_PACK = (96, 120, 60)


def wxyz_from_matrices(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) quaternions w-x-y-z (viser's order)."""
    xyzw = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1).reshape(R.shape[:-2] + (4,))


def _frame_along(v: np.ndarray) -> np.ndarray:
    """A rotation whose x axis is ``v`` (normalized)."""
    x = v / np.linalg.norm(v)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


@dataclass(frozen=True)
class Shape:
    """One drawn segment: an ellipsoid (semi-axes ``size``) or a box (edge lengths ``size``), placed by
    ``X_seg_shape`` in the segment frame."""
    segment: int
    name: str
    kind: str                 # "ellipsoid" or "box"
    size: np.ndarray          # (3,)
    X_seg_shape: np.ndarray   # 4x4
    color: tuple


def _shape(k: int, seg) -> Shape:
    L = float(np.linalg.norm(seg.tip)) or max(seg.length, 0.05)
    if seg.name == "backpack":
        return Shape(k, seg.name, "box", np.array([0.4 * L, L, 0.7 * L]), np.eye(4), COLOR_PACK)
    r = math.sqrt(max(seg.mass, 1e-3) / (DENSITY * math.pi * L))
    X = np.eye(4)
    X[:3, :3] = _frame_along(seg.tip) if np.linalg.norm(seg.tip) > 1e-9 else np.eye(3)
    X[:3, 3] = seg.tip / 2
    side = COLOR_RIGHT if seg.name.endswith("_r") else COLOR_LEFT if seg.name.endswith("_l") else COLOR_TRUNK
    return Shape(k, seg.name, "ellipsoid", np.array([L / 2 + 0.3 * r, r, r]), X, side)


@dataclass
class Motion:
    """A result prepared for drawing (see the module docstring).  ``n_strides`` may be changed."""
    result: dict
    n_strides: int = 3
    tree: object = field(init=False)
    shapes: list = field(init=False)

    def __post_init__(self):
        r = self.result
        self.tree = build_tree(r)
        self.st = read_stride(r)
        self.shapes = [_shape(k, s) for k, s in enumerate(self.tree.segments)]
        self.seg_index = {s.name: k for k, s in enumerate(self.tree.segments)}
        self.t = self.st.time_s - self.st.time_s[0]
        self.T = float(self.t[-1])
        self.n = len(self.t)
        names = self.st.dof_names
        self.ix = names.index("pelvis_tx")
        self.D = float(self.st.q[-1, self.ix] - self.st.q[0, self.ix])
        self.mass_kg = float(r["model"].get("subject", {}).get("mass_kg", r["model"]["total_mass_kg"]))
        self.bw_n = self.mass_kg * G
        self.com = np.array(r["stride"]["com_m"], float)
        self.zmp = _points(r["stride"].get("zmp_m"), self.n)
        self.contact = {s: self.st.contact[s] for s in SIDES}
        # poses at the samples (for footprints, traces and the CoP check)
        self.sample_seg_X = np.array([self.segment_poses(q) for q in self.st.q])  # (n, nseg, 4, 4)
        self.cop_ok = {}
        self.cop_off_foot = 0
        for s in SIDES:
            centre = self._foot_centre(s)                                  # (n, 3)
            cop = self.st.cop_m[s]
            d = np.linalg.norm((cop - centre)[:, [0, 2]], axis=1)
            ok = self.st.loaded(s) & self.contact[s] & (d <= COP_MAX_OFF_FOOT_M)
            self.cop_off_foot += int(np.sum(self.st.loaded(s) & self.contact[s] & ~(d <= COP_MAX_OFF_FOOT_M)))
            self.cop_ok[s] = ok

    # -------------------------------------------------------------- kinematics
    def segment_poses(self, q) -> np.ndarray:
        X_links = self.tree.link_poses(q)
        return np.array([X_links[s.link] @ s.X_link_seg for s in self.tree.segments])

    def _foot_centre(self, side) -> np.ndarray:
        heel, toes = (self.seg_index[n] for n in FOOT_SEGMENTS[side])
        p_heel = self.sample_seg_X[:, heel, :3, 3]
        tip = self.tree.segments[toes].tip
        p_toe = (self.sample_seg_X[:, toes, :3, :3] @ tip) + self.sample_seg_X[:, toes, :3, 3]
        return (p_heel + p_toe) / 2

    @property
    def duration(self) -> float:
        return self.n_strides * self.T

    def locate(self, t: float) -> tuple[int, float, int, float]:
        """Global time -> (stride k, in-stride time, sample index i at or before, fraction to i+1)."""
        t = min(max(float(t), 0.0), self.duration)
        k = min(int(t // self.T), self.n_strides - 1) if self.T > 0 else 0
        tau = t - k * self.T
        i = int(np.searchsorted(self.t, tau, side="right") - 1)
        i = min(max(i, 0), self.n - 2)
        f = (tau - self.t[i]) / (self.t[i + 1] - self.t[i])
        return k, tau, i, float(min(max(f, 0.0), 1.0))

    def q_at(self, t: float) -> np.ndarray:
        k, _, i, f = self.locate(t)
        q = (1 - f) * self.st.q[i] + f * self.st.q[i + 1]
        q = q.copy()
        q[self.ix] += k * self.D
        return q

    def offset(self, k: int) -> np.ndarray:
        return np.array([k * self.D, 0.0, 0.0])

    def shape_instances(self, X_seg: np.ndarray, kind: str = "ellipsoid"):
        """World (positions, wxyzs, sizes, colors) of the shapes of ``kind`` for segment poses ``X_seg``."""
        sh = [s for s in self.shapes if s.kind == kind]
        X = np.array([X_seg[s.segment] @ s.X_seg_shape for s in sh]).reshape(-1, 4, 4)
        return (X[:, :3, 3], wxyz_from_matrices(X[:, :3, :3]), np.array([s.size for s in sh]).reshape(-1, 3),
                np.array([s.color for s in sh], dtype=np.uint8).reshape(-1, 3))

    # -------------------------------------------------------------- what is shown at time t
    def phase(self, t: float) -> str:
        _, _, i, f = self.locate(t)
        j = i + 1 if f > 0.5 else i
        r, l = bool(self.contact["right"][j]), bool(self.contact["left"][j])
        return "double support" if r and l else "support right" if r else "support left" if l else "flight"

    def percent(self, t: float) -> float:
        _, tau, _, _ = self.locate(t)
        return 100.0 * tau / self.T if self.T else 0.0

    def grf_arrows(self, t: float) -> dict:
        """side -> (start, end) of the GRF arrow at time t, or None (no contact, no load, CoP off the foot)."""
        k, _, i, f = self.locate(t)
        j = i + 1 if f > 0.5 else i
        out = {}
        for s in SIDES:
            if self.cop_ok[s][j]:
                p = self.st.cop_m[s][j] + self.offset(k)
                out[s] = (p, p + self.st.grf_n[s][j] / self.bw_n * BW_ARROW_M)
            else:
                out[s] = None
        return out

    def grf_bw(self, t: float) -> dict:
        _, _, i, f = self.locate(t)
        j = i + 1 if f > 0.5 else i
        return {s: self.st.grf_n[s][j] / self.bw_n for s in SIDES}

    def com_at(self, t: float) -> np.ndarray:
        k, _, i, f = self.locate(t)
        return (1 - f) * self.com[i] + f * self.com[i + 1] + self.offset(k)

    # -------------------------------------------------------------- static decorations over n strides
    def footprints(self):
        """(positions, wxyzs, sizes) of flat ellipses under each stance foot at mid-stance, every stride."""
        pos, rot, size = [], [], []
        for s in SIDES:
            c = self.contact[s].astype(int)
            starts = np.flatnonzero(np.diff(np.r_[0, c]) == 1)
            ends = np.flatnonzero(np.diff(np.r_[c, 0]) == -1)
            heel_i, toe_i = (self.seg_index[n] for n in FOOT_SEGMENTS[s])
            for a, b in zip(starts, ends):
                if b - a < 2:  # the stride's last sample is the next stride's first: not a new step
                    continue
                m = (a + b) // 2
                Xh, Xt = self.sample_seg_X[m, heel_i], self.sample_seg_X[m, toe_i]
                p0 = Xh[:3, 3]
                p1 = Xt[:3, :3] @ self.tree.segments[toe_i].tip + Xt[:3, 3]
                d = (p1 - p0) * np.array([1.0, 0.0, 1.0])
                L = float(np.linalg.norm(d)) or 0.2
                yaw = math.atan2(-d[2], d[0])
                for k in range(self.n_strides):
                    centre = (p0 + p1) / 2 + self.offset(k)
                    pos.append([centre[0], 0.002, centre[2]])
                    rot.append([math.cos(yaw / 2), 0.0, math.sin(yaw / 2), 0.0])
                    size.append([L / 2 + 0.02, 0.002, 0.05])
        return np.array(pos).reshape(-1, 3), np.array(rot).reshape(-1, 4), np.array(size).reshape(-1, 3)

    def com_path(self) -> np.ndarray:
        pts = np.concatenate([self.com[:-1] + self.offset(k) for k in range(self.n_strides)] + [
            self.com[-1:] + self.offset(self.n_strides - 1)])
        return _segments(pts)

    def cop_trace(self) -> np.ndarray:
        """Line segments (M, 2, 3) along each foot's CoP while it is loaded (drawn on the ground)."""
        segs = []
        for s in SIDES:
            ok = self.cop_ok[s]
            cop = self.st.cop_m[s]
            for k in range(self.n_strides):
                for j in range(self.n - 1):
                    if ok[j] and ok[j + 1]:
                        segs.append([cop[j] + self.offset(k), cop[j + 1] + self.offset(k)])
        a = np.array(segs).reshape(-1, 2, 3)
        a[:, :, 1] = 0.004
        return a

    def zmp_trace(self) -> np.ndarray:
        ok = np.isfinite(self.zmp[:, 0]) & (self.cop_ok["right"] | self.cop_ok["left"])
        segs = [[self.zmp[j] + self.offset(k), self.zmp[j + 1] + self.offset(k)]
                for k in range(self.n_strides) for j in range(self.n - 1) if ok[j] and ok[j + 1]]
        a = np.array(segs).reshape(-1, 2, 3)
        a[:, :, 1] = 0.006
        return a


def _points(v, n) -> np.ndarray:
    out = np.full((n, 3), np.nan)
    if isinstance(v, list) and len(v) == n:
        for k, p in enumerate(v):
            if p is not None:
                out[k] = p
    return out


def _segments(pts: np.ndarray) -> np.ndarray:
    return np.stack([pts[:-1], pts[1:]], axis=1)
