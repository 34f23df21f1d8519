"""The result's skeleton as plain numpy: the kinematic tree read from ``model.urdf``, the anatomical
segments from ``model.segments``, forward kinematics, and the grouping of DOF into bodies and joints.

The URDF in the result is the solver's exact model (one URDF joint per DOF, named after it; link
``<dof>_link`` moves with that DOF; inertial blocks are the merged rigid bodies).  Reading it, not
rebuilding the skeleton, keeps every export a function of the result alone.

Bodies and joints (what OpenSim and BVH see)
    A *body* is a link that carries anatomical segments (its first segment names the body and gives
    its frame; the other segments on that link are welded to it), or a massless link where the chain
    cannot be folded further: a branch point, a leaf, a link whose child row has a translation (a new
    joint centre), or where the joint would exceed three rotations, three translations, or have a
    translation after a rotation.  The links from one body to the next form one *joint*: inside it
    only the first row has a translation, so its motion is, exactly,

        X_parent_link_child_link(q) = T(p1) · T(sum_t a_t q_t) · prod_r Rot(a_r, q_r) · R_k

    with constant axes ``a_j = rotation(O_1 ... O_j) · z`` (the row's z axis carried by the constant
    parts before it) and ``R_k`` the rotation of ``O_1 ... O_k``: a joint centre ``p1`` fixed in the
    parent, translations along fixed axes, then an intrinsic rotation sequence, which is what an OpenSim
    ``CustomJoint`` (and a BVH joint) does.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ._result import ExportError

Z = np.array([0.0, 0.0, 1.0])


def rot(axis, angle) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` by ``angle`` (Rodrigues)."""
    a = np.asarray(axis, float)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def rpy_matrix(roll, pitch, yaw) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot([0, 0, 1], yaw) @ rot([0, 1, 0], pitch) @ rot([1, 0, 0], roll)


def homog(R=None, p=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


@dataclass(frozen=True)
class Link:
    name: str            # the DOF name (URDF joint name); the URDF link is ``<name>_link``
    kind: str            # "revolute" or "prismatic"
    parent: int          # index into Tree.links, -1 for the world
    X_origin: np.ndarray  # 4x4, parent link frame -> this row's frame before its motion
    lower: float
    upper: float
    mass: float          # merged rigid body carried by the link (URDF inertial)


@dataclass(frozen=True)
class Segment:
    name: str
    link: int
    X_link_seg: np.ndarray
    mass: float
    com: np.ndarray      # segment frame
    inertia: np.ndarray  # about the COM, segment axes
    length: float
    tip: np.ndarray      # segment frame


@dataclass(frozen=True)
class Joint:
    """A group of DOF moving ``child`` body relative to ``parent`` body (see the module docstring).

    Frames: ``X_parent_F`` is the joint frame F on the parent body (parallel to the parent body frame,
    origin at the joint centre), ``X_child_G`` the frame G on the child body that coincides with F when
    every DOF of the joint is zero; ``axes_F`` the DOF axes in F, in row order.
    """
    parent: int          # index into Tree.bodies, -1 for the world
    child: int
    dofs: tuple          # link indices, root to tip
    axes_F: tuple        # unit 3-vectors in F
    X_parent_F: np.ndarray
    X_child_G: np.ndarray


@dataclass(frozen=True)
class Body:
    name: str
    link: int
    X_link_body: np.ndarray          # body frame in its link frame
    segment: int                     # index into Tree.segments of the body's own segment, -1 if massless
    welded: tuple                    # indices of further segments on the same link (welded to the body)


@dataclass(frozen=True)
class Tree:
    name: str
    links: tuple
    segments: tuple
    bodies: tuple
    joints: tuple                    # joints[i] moves bodies[i]'s (one joint per body, same order)

    @property
    def dof_names(self):
        return [l.name for l in self.links]

    def link_poses(self, q) -> list:
        """World 4x4 pose of every link frame for configuration ``q`` (solver DOF order)."""
        X = []
        for i, L in enumerate(self.links):
            M = np.eye(4)
            if L.kind == "revolute":
                M[:3, :3] = rot(Z, q[i])
            else:
                M[2, 3] = q[i]
            Xp = np.eye(4) if L.parent < 0 else X[L.parent]
            X.append(Xp @ L.X_origin @ M)
        return X


def _floats(text, n):
    try:
        v = [float(x) for x in (text or "").split()]
    except ValueError:
        v = []
    if len(v) != n:
        raise ExportError(f"result 'model.urdf': expected {n} numbers, got {text!r}")
    return v


def _parse_urdf(urdf: str, dof_names: list):
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as e:
        raise ExportError(f"result 'model.urdf' is not valid XML: {e}") from None
    masses = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        masses[link.get("name")] = float(m.get("value")) if m is not None else 0.0
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = []
    index = {}
    for name in dof_names:
        j = joints.get(name)
        if j is None:
            raise ExportError(f"result 'model.urdf' has no joint for DOF {name!r}")
        kind = j.get("type")
        if kind not in ("revolute", "prismatic"):
            raise ExportError(f"result 'model.urdf': joint {name!r} has type {kind!r}")
        if j.find("parent") is None or j.find("child") is None:
            raise ExportError(f"result 'model.urdf': joint {name!r} needs <parent> and <child>")
        parent = j.find("parent").get("link", "")
        child = j.find("child").get("link", "")
        if child != f"{name}_link":
            raise ExportError(f"result 'model.urdf': joint {name!r} moves {child!r}, expected '{name}_link'")
        if parent == "world":
            pi = -1
        elif parent.endswith("_link") and parent[:-5] in index:
            pi = index[parent[:-5]]
        else:
            raise ExportError(f"result 'model.urdf': joint {name!r} has parent {parent!r} that is not an "
                              f"earlier DOF's link (dof_names must be in tree order)")
        o = j.find("origin")
        xyz = _floats(o.get("xyz"), 3) if o is not None else [0.0] * 3
        rpy = _floats(o.get("rpy"), 3) if o is not None else [0.0] * 3
        ax = _floats(j.find("axis").get("xyz") if j.find("axis") is not None else "1 0 0", 3)
        if not np.allclose(ax, [0, 0, 1]):
            raise ExportError(f"result 'model.urdf': joint {name!r} axis must be z (0 0 1), got {ax}")
        lim = j.find("limit")
        lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
        index[name] = len(links)
        links.append(Link(name, kind, pi, homog(rpy_matrix(*rpy), xyz), lo, hi, masses.get(child, 0.0)))
    return links


def _parse_segments(model: dict, names: list):
    segs = []
    for k, s in enumerate(model["segments"]):
        try:
            segs.append(Segment(str(s["name"]), names.index(s["link"]), np.array(s["pose_in_link"], float),
                                float(s["mass_kg"]), np.array(s["com_m"], float),
                                np.array(s["inertia_kgm2"], float), float(s.get("length_m", 0.0)),
                                np.array(s.get("tip_m", [0, 0, 0]), float)))
        except (KeyError, ValueError, TypeError) as e:
            raise ExportError(f"result 'model.segments[{k}]' is malformed ({e})") from None
        if segs[-1].X_link_seg.shape != (4, 4) or segs[-1].inertia.shape != (3, 3):
            raise ExportError(f"result 'model.segments[{k}]': pose_in_link must be 4x4, inertia 3x3")
    return segs


def _joint_ok(links, chain) -> bool:
    """Can ``chain`` (link indices, root to tip) be one CustomJoint?"""
    kinds = [links[i].kind for i in chain]
    nr, nt = kinds.count("revolute"), kinds.count("prismatic")
    if nr > 3 or nt > 3:
        return False
    if "revolute" in kinds and "prismatic" in kinds[kinds.index("revolute"):]:
        return False
    return all(np.allclose(links[i].X_origin[:3, 3], 0.0, atol=1e-12) for i in chain[1:])


def build_tree(result: dict) -> Tree:
    model = result["model"]
    names = list(model["dof_names"])
    links = _parse_urdf(model["urdf"], names)
    segs = _parse_segments(model, names)
    for i, L in enumerate(links):
        m = sum(s.mass for s in segs if s.link == i)
        if abs(m - L.mass) > 1e-9 * max(1.0, L.mass):
            raise ExportError(f"result model is inconsistent: link {L.name!r} has URDF mass {L.mass} but its "
                              f"segments add up to {m}")
    children = {i: [] for i in range(-1, len(links))}
    for i, L in enumerate(links):
        children[L.parent].append(i)
    is_body = [any(s.link == i for s in segs) or len(children[i]) != 1
               or not np.allclose(links[children[i][0]].X_origin[:3, 3], 0.0, atol=1e-12) for i in range(len(links))]

    def chain_to(b):
        chain = [b]
        while links[chain[-1]].parent >= 0 and not is_body[links[chain[-1]].parent]:
            chain.append(links[chain[-1]].parent)
        return chain[::-1]

    changed = True
    while changed:  # split joints that a CustomJoint cannot represent with massless bodies
        changed = False
        for b in [i for i in range(len(links)) if is_body[i]]:
            chain = chain_to(b)
            if not _joint_ok(links, chain):
                for cut in range(len(chain) - 1, 0, -1):
                    if _joint_ok(links, chain[:cut]):
                        is_body[chain[cut - 1]] = True
                        changed = True
                        break
                else:
                    raise ExportError(f"cannot map the rows ending at {links[b].name!r} onto joints")
    bodies, joints, body_of_link = [], [], {}
    for i in (i for i in range(len(links)) if is_body[i]):
        chain = chain_to(i)
        pb = body_of_link.get(links[chain[0]].parent, -1)
        X_pl_body = np.eye(4) if pb < 0 else bodies[pb].X_link_body
        C = np.eye(4)
        axes_link = []
        for j in chain:
            C = C @ links[j].X_origin
            axes_link.append(C[:3, :3] @ Z)
        R_F = X_pl_body[:3, :3]                     # F parallel to the parent body frame
        X_parent_F = np.linalg.inv(X_pl_body) @ homog(R_F, links[chain[0]].X_origin[:3, 3])
        X_link_G = homog(C[:3, :3].T @ R_F)        # the child-link frame that is F at q = 0
        own = [k for k, s in enumerate(segs) if s.link == i]
        if own:
            body = Body(segs[own[0]].name, i, segs[own[0]].X_link_seg, own[0], tuple(own[1:]))
        else:  # massless: its frame is G (parallel to the parent body at q = 0, at the joint centre)
            body = Body(f"{links[i].name}_link", i, X_link_G, -1, ())
        body_of_link[i] = len(bodies)
        bodies.append(body)
        joints.append(Joint(pb, len(bodies) - 1, tuple(chain), tuple(R_F.T @ a for a in axes_link), X_parent_F,
                            np.linalg.inv(body.X_link_body) @ X_link_G))
    return Tree(str(model.get("name", "model")), tuple(links), tuple(segs), tuple(bodies), tuple(joints))
