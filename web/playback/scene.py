"""Scene nodes of a playback on a viser ``SceneApi`` (a client's own scene, or a recorder's): the ground,
one runner (solid segments, backpack, GRF arrows, COM marker), its footprints and traces, and a ghost
runner for comparison.  :class:`RunnerNodes` poses everything for a time ``t`` in one atomic update.

Node names (what a browser's scene tree shows); everything hangs from ``/world``, which "camera
follows" moves backwards under a still camera (the user's own orbit is left alone)::

    /world                    frame
    /world/ground             grid on the x-z plane (y up)
    /<prefix>/segments        frame; under it one ellipsoid mesh per anatomical segment
                              (e.g. /<prefix>/segments/femur_r)
    /<prefix>/backpack        box (only when the model has one)
    /<prefix>/com             COM marker
    /<prefix>/grf_right, /<prefix>/grf_left      frames at the CoP pointing along the force (support
                              only), each with an ``arrow`` child along its +x; labels in BW
    /<prefix>/footprints, /<prefix>/trace_com, /<prefix>/trace_cop, /<prefix>/trace_zmp

with ``<prefix>`` ``/world/runner`` (the job) or ``/world/ghost`` (the compared job).

Everything that moves is moved by node **poses** (``position`` / ``wxyz``), never by mesh data
(``batched_positions``, arrow ``points``): viser's client applies poses in the frame in which the
message batch arrives, but props through a React re-render and effect, i.e. one rendered frame later.
In software rendering at 2-3 frames per second that frame is 0.3-0.5 s of motion: a batched body
trailed the backpack, the COM marker and the moving world (camera follow) by up to a metre, and a
freshly shown GRF arrow was drawn with its old points.  Only an arrow's length (its points, in its own
frame) is props, so at worst the length is one frame old, never its place or direction.
"""
from __future__ import annotations

import math

import numpy as np

from .motion import SIDES, Motion

GHOST_COLOR = (150, 150, 150)


def unit_sphere(n_lon: int = 18, n_lat: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere of radius 1: (vertices (V, 3), faces (F, 3))."""
    verts = [[0.0, 0.0, 1.0]]
    for i in range(1, n_lat):
        th = math.pi * i / n_lat
        for j in range(n_lon):
            ph = 2 * math.pi * j / n_lon
            verts.append([math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)])
    verts.append([0.0, 0.0, -1.0])
    faces = []
    ring = lambda i, j: 1 + (i - 1) * n_lon + (j % n_lon)  # noqa: E731
    for j in range(n_lon):
        faces.append([0, ring(1, j), ring(1, j + 1)])
    for i in range(1, n_lat - 1):
        for j in range(n_lon):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            faces += [[a, c, b], [b, c, d]]
    last = len(verts) - 1
    for j in range(n_lon):
        faces.append([last, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)])
    return np.array(verts, np.float32), np.array(faces, np.uint32)


SPHERE = unit_sphere()


def _arrow_points(length: float) -> np.ndarray:
    """One arrow from the origin along +x (its frame's), ``length`` long: shape (1, 2, 3)."""
    return np.array([[[0.0, 0.0, 0.0], [length, 0.0, 0.0]]], np.float32)


def _wxyz_x_to(v: np.ndarray) -> np.ndarray:
    """A quaternion (w-x-y-z) turning +x onto the direction of ``v`` (the shortest rotation)."""
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    d = np.asarray(v, float) / n
    axis = np.cross([1.0, 0.0, 0.0], d)
    s, c = float(np.linalg.norm(axis)), float(d[0])
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 0.0, 1.0, 0.0])
    half = math.atan2(s, c) / 2
    return np.concatenate([[math.cos(half)], axis / s * math.sin(half)])


RUNNER = "/world/runner"
GHOST = "/world/ghost"


def add_ground(scene, motion: Motion):
    """The world frame (returned) with the ground grid; y up, plain lights (no environment map: it
    washes the segment colours out, and it would be fetched from the network)."""
    scene.set_up_direction("+y")
    scene.configure_environment_map(None)
    scene.add_light_hemisphere("/light_sky", sky_color=(255, 255, 255), ground_color=(120, 110, 100), intensity=1.2)
    world = scene.add_frame("/world", show_axes=False)
    scene.add_grid("/world/ground", width=2 * (10 * abs(motion.D) + 5), height=8.0, plane="xz", cell_size=0.1,
                   section_size=1.0, position=(0.0, 0.0, 0.0))
    return world


class RunnerNodes:
    """The nodes of one runner; ``ghost`` draws it translucent grey with no decorations."""

    def __init__(self, scene, motion: Motion, prefix: str = RUNNER, ghost: bool = False):
        self.scene, self.m, self.prefix, self.ghost = scene, motion, prefix, ghost
        self.offset_x = None   # for a ghost: callable t -> x shift (phase-aligned with the main runner)
        X = motion.segment_poses(motion.q_at(0.0))
        pos, wxyz, size, color = motion.shape_instances(X)
        if ghost:
            color = np.tile(np.array(GHOST_COLOR, np.uint8), (len(pos), 1))
        v, f = SPHERE
        self.body = scene.add_frame(f"{prefix}/segments", show_axes=False)
        names = [sh.name for sh in motion.shapes if sh.kind == "ellipsoid"]
        self.parts = [scene.add_mesh_simple(f"{prefix}/segments/{n}", (v * sz).astype(np.float32), f,
                                            color=tuple(int(c) for c in col), opacity=0.35 if ghost else None,
                                            position=p_, wxyz=q_, cast_shadow=not ghost)
                      for n, p_, q_, sz, col in zip(names, pos, wxyz, size, color)]
        self.pack = None
        bp, bw, bs, _ = motion.shape_instances(X, "box")
        if len(bp):
            self.pack = scene.add_box(f"{prefix}/backpack", dimensions=tuple(bs[0]),
                                      color=GHOST_COLOR if ghost else (96, 120, 60), position=bp[0], wxyz=bw[0],
                                      opacity=0.35 if ghost else None)
        self.grf, self.grf_arrow, self.grf_label, self.com = {}, {}, {}, None
        self.decorations = []
        if not ghost:
            self.com = scene.add_icosphere(f"{prefix}/com", radius=0.035, color=(20, 20, 20),
                                           position=motion.com_at(0.0))
            for s, c in zip(SIDES, ((200, 30, 30), (30, 60, 200))):
                self.grf[s] = scene.add_frame(f"{prefix}/grf_{s}", show_axes=False, visible=False)
                self.grf_arrow[s] = scene.add_arrows(f"{prefix}/grf_{s}/arrow", points=_arrow_points(0.01),
                                                     colors=c, shaft_radius=0.012, head_radius=0.03,
                                                     head_length=0.06)
                self.grf_label[s] = scene.add_label(f"{prefix}/grf_{s}_label", "", visible=False,
                                                    font_screen_scale=0.8)
            self.add_decorations()

    def add_decorations(self) -> None:
        """Footprints and traces over the current number of strides (re-added when that changes)."""
        for h in self.decorations:
            h.remove()
        m, p = self.m, self.prefix
        self.decorations = []
        fp, fw, fs = m.footprints()
        if len(fp):
            v, f = SPHERE
            self.decorations.append(self.scene.add_batched_meshes_simple(
                f"{p}/footprints", v, f, batched_wxyzs=fw, batched_positions=fp, batched_scales=fs,
                batched_colors=(70, 70, 70), opacity=0.55, lod="off", cast_shadow=False, receive_shadow=False))
        self.decorations.append(self.scene.add_line_segments(f"{p}/trace_com", m.com_path(), (20, 20, 20),
                                                             thickness=0.006))
        for name, tr, c in (("trace_cop", m.cop_trace(), (230, 120, 0)), ("trace_zmp", m.zmp_trace(), (150, 0, 170))):
            if len(tr):
                self.decorations.append(self.scene.add_line_segments(f"{p}/{name}", tr, c, thickness=0.008))

    def set_time(self, t: float, dx: float = 0.0) -> None:
        """Pose for time ``t`` (a ghost: ``t`` is its own time, ``dx`` an x shift)."""
        m = self.m
        X = m.segment_poses(m.q_at(t))
        if dx:
            X = X.copy()
            X[:, 0, 3] += dx
        pos, wxyz, _, _ = m.shape_instances(X)
        for h, p_, q_ in zip(self.parts, pos, wxyz):
            h.position, h.wxyz = p_, q_
        if self.pack is not None:
            bp, bw, _, _ = m.shape_instances(X, "box")
            self.pack.position, self.pack.wxyz = bp[0], bw[0]
        if self.ghost:
            return
        self.com.position = m.com_at(t)
        arrows, bw_ = m.grf_arrows(t), m.grf_bw(t)
        for s in SIDES:
            a = arrows[s]
            if a is None:
                self.grf[s].visible = False
                self.grf_label[s].visible = False
                continue
            v = a[1] - a[0]
            L = float(np.linalg.norm(v))
            self.grf[s].position = a[0]
            self.grf[s].wxyz = _wxyz_x_to(v)
            self.grf_arrow[s].points = _arrow_points(max(L, 1e-3))
            self.grf[s].visible = True
            self.grf_label[s].text = f"{s} {np.linalg.norm(bw_[s]):.2f} BW"
            self.grf_label[s].position = a[1] + np.array([0.0, 0.05, 0.0])
            self.grf_label[s].visible = True

    def remove(self) -> None:
        for h in [*self.parts, self.body, self.pack, self.com, *self.grf_arrow.values(), *self.grf.values(),
                  *self.grf_label.values(), *self.decorations]:
            if h is not None:
                h.remove()
