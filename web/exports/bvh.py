"""BVH export (BioVision Hierarchy) for animation tools.

Hierarchy
    One BVH joint per body of :mod:`web.exports._tree` (every anatomical segment, named after it, plus
    the massless bodies some joints need, e.g. ``clav_protraction_r_link`` in ``full55``), in the
    model's tree: the root is the pelvis.  Segments rigidly fixed to a moving one (``lower26``'s head
    and arms on the thorax, the backpack) are joints of their own whose channels are constant.  A BVH
    joint's frame is the segment's anatomical frame at its joint centre; at zero channels every frame
    is parallel to the world (x forward, y up, z right: BVH's y-up convention), i.e. the rest pose is
    the model's neutral standing posture.  ``OFFSET`` is the joint centre in the parent joint's frame;
    leaves end in an ``End Site`` at the segment's distal tip.  Lengths in centimetres (``unit="cm"``,
    the usual BVH scale) or metres (``unit="m"``).

Channels and Euler order
    Root: ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``; every other joint:
    ``Zrotation Xrotation Yrotation``.  Rotations are intrinsic in the listed order (BVH's convention:
    ``R = Rz(z) · Rx(x) · Ry(y)``, ``world_child = world_parent · T(offset) · R``), in degrees.  Z-X-Y is
    the order of the model's anatomical joints (flexion/extension about z, ab/adduction or bending about
    x, axial rotation about y), so for the hips, spine, pelvis and ankles a channel *is* one solver DOF
    (with a sign flip where the left side's axis is mirrored); the angles are computed from each joint's
    relative rotation matrix, so every joint is reproduced exactly whatever its axes.  Angles are
    unwrapped over time (no 360 degree jumps).

Motion
    The stride resampled at ``fps`` frames per second (default 120): frames at ``t0 + k / fps`` for
    ``k = 0 .. floor((t_end - t0) fps)``, the joint coordinates interpolated piecewise-cubically from the
    samples' q and qd (cubic Hermite), then posed by forward kinematics.
"""
from __future__ import annotations

import math

import numpy as np

from ._result import ExportError, stride
from ._tree import Tree, build_tree

__all__ = ["to_bvh", "DEFAULT_FPS", "frame_times", "resample_q", "euler_zxy"]

DEFAULT_FPS = 120.0
UNITS = {"cm": 100.0, "m": 1.0}


def euler_zxy(R) -> np.ndarray:
    """Angles (z, x, y) in radians with R = Rz(z) Rx(x) Ry(y)."""
    R = np.asarray(R, float)
    x = math.asin(max(-1.0, min(1.0, R[2, 1])))
    if abs(R[2, 1]) < 1 - 1e-12:
        z = math.atan2(-R[0, 1], R[1, 1])
        y = math.atan2(-R[2, 0], R[2, 2])
    else:  # gimbal lock: put everything on z
        z, y = math.atan2(R[1, 0], R[0, 0]), 0.0
    return np.array([z, x, y])


def frame_times(t, fps: float) -> np.ndarray:
    n = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    return t[0] + np.arange(n) / fps


def resample_q(t, q, qd, t_new) -> np.ndarray:
    """Cubic Hermite interpolation of every column of q (with derivatives qd) at ``t_new``."""
    k = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 2)
    h = t[k + 1] - t[k]
    s = ((t_new - t[k]) / h)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * q[k] + h10 * h[:, None] * qd[k] + h01 * q[k + 1] + h11 * h[:, None] * qd[k + 1]


def _joints(tree: Tree):
    """BVH joints as (name, parent index or -1, source): source ("body", i) or ("weld", body i, segment k)."""
    out, index = [], {}
    for jt in tree.joints:
        b = tree.bodies[jt.child]
        parent = -1 if jt.parent < 0 else index[("body", jt.parent)]
        index[("body", jt.child)] = len(out)
        out.append((b.name, parent, ("body", jt.child)))
        for w in b.welded:
            out.append((tree.segments[w].name, index[("body", jt.child)], ("weld", jt.child, w)))
    return out


def _frames_world(tree: Tree, joints, q) -> list:
    """World 4x4 of every BVH joint frame for configuration q."""
    X_link = tree.link_poses(q)
    out = []
    for _, _, src in joints:
        if src[0] == "body":
            jt = tree.joints[src[1]]
            b = tree.bodies[src[1]]
            out.append(X_link[b.link] @ b.X_link_body @ jt.X_child_G)
        else:
            out.append(X_link[tree.segments[src[2]].link] @ tree.segments[src[2]].X_link_seg)
    return out


def _tip_in_frame(tree: Tree, src) -> np.ndarray:
    """Distal tip of the joint's segment in the BVH joint frame (for End Site)."""
    if src[0] == "weld":
        return tree.segments[src[2]].tip
    b = tree.bodies[src[1]]
    jt = tree.joints[src[1]]
    if b.segment < 0:
        return np.zeros(3)
    G_in_body = jt.X_child_G
    return (np.linalg.inv(G_in_body) @ np.append(tree.segments[b.segment].tip, 1.0))[:3]


def to_bvh(result: dict, fps: float = DEFAULT_FPS, unit: str = "cm") -> str:
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 1 <= fps <= 1000):
        raise ExportError(f"fps must be between 1 and 1000 frames per second, got {fps!r}")
    if unit not in UNITS:
        raise ExportError(f"unit must be one of {sorted(UNITS)}, got {unit!r}")
    scale = UNITS[unit]
    tree = build_tree(result)
    st = stride(result)
    root = tree.joints[0]
    kinds = [tree.links[i].kind for i in root.dofs]
    if root.parent != -1 or kinds != ["prismatic"] * 3 + ["revolute"] * 3:
        raise ExportError("BVH needs a root body moved by three translations and three rotations")
    if any(tree.links[i].kind == "prismatic" for jt in tree.joints[1:] for i in jt.dofs):
        raise ExportError("BVH cannot represent a translation below the root")
    joints = _joints(tree)
    children = {i: [] for i in range(-1, len(joints))}
    for i, (_, p, _) in enumerate(joints):
        children[p].append(i)

    # offsets: the joint centre in the parent joint frame; both are fixed in the parent body, so any pose
    # gives the same value: take the neutral one
    W0 = _frames_world(tree, joints, np.zeros(len(tree.links)))
    offsets = [np.zeros(3) if p < 0 else (np.linalg.inv(W0[p]) @ W0[i])[:3, 3] for i, (_, p, _) in enumerate(joints)]

    t = frame_times(st.time_s, float(fps))
    Q = resample_q(st.time_s, st.q, st.qd, t)
    motion = np.empty((len(t), 3 + 3 * len(joints)))
    for k, q in enumerate(Q):
        W = _frames_world(tree, joints, q)
        motion[k, :3] = W[0][:3, 3] * scale
        for i, (_, p, _) in enumerate(joints):
            R = W[i][:3, :3] if p < 0 else W[p][:3, :3].T @ W[i][:3, :3]
            motion[k, 3 + 3 * i:6 + 3 * i] = euler_zxy(R)
    motion[:, 3:] = np.degrees(np.unwrap(motion[:, 3:], axis=0))

    f = lambda v: " ".join(f"{round(x * scale, 6) + 0.0:.6f}" for x in v)
    lines = ["HIERARCHY"]

    def emit(i, depth):
        name, p, src = joints[i]
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if p < 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {f(offsets[i])}")
        lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation" if p < 0
                     else f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
        if children[i]:
            for c in children[i]:
                emit(c, depth + 1)
        else:
            lines.append(f"{pad}  End Site")
            lines.append(pad + "  {")
            lines.append(f"{pad}    OFFSET {f(_tip_in_frame(tree, src))}")
            lines.append(pad + "  }")
        lines.append(pad + "}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {len(t)}", f"Frame Time: {1.0 / fps:.8f}"]
    lines += [" ".join(f"{round(x, 6) + 0.0:.6f}" for x in row) for row in motion]
    return "\n".join(lines) + "\n"
