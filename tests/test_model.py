"""Tests for solver.model (skeleton), solver.urdf (export) and solver.contact (rolling sole)."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from conftest import S_MIRROR, neutral_q, pin_model, poses, segment_pose, skeleton
from solver import anthropometry as A
from solver import contact
from solver.contact import Sole
from solver.model import build_skeleton, rot
from solver.urdf import to_urdf

MODELS = ["lower26", "full55"]
SEXES = ["female", "male"]
LIMB_PARTS = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")

LOWER26_NAMES = (
    ["pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation"]
    + [f"{b}_{s}" for s in "rl" for b in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle",
                                           "ankle_angle", "subtalar_angle", "mtp_angle")]
    + [f"{lvl}_{m}" for lvl in ("lumbar", "thoracic") for m in ("extension", "bending", "rotation")])
FULL55_EXTRA = (
    [f"{lvl}_{m}" for lvl in ("neck_lower", "neck_mid", "neck_upper") for m in ("extension", "bending", "rotation")]
    + ["head_extension", "head_bending"]
    + [f"{b}_{s}" for s in "rl" for b in ("clav_elevation", "clav_protraction", "arm_flex", "arm_add", "arm_rot",
                                           "elbow_flex", "pro_sup", "wrist_flex", "wrist_dev")])
# rows that start an anatomical joint (general fixed transform); every other row is of pure DH form
GROUP_FIRST = {"pelvis_tx", "lumbar_extension", "thoracic_extension", "neck_lower_extension",
               "neck_mid_extension", "neck_upper_extension", "head_extension"} | {
    f"{b}_{s}" for s in "rl" for b in ("hip_flexion", "knee_angle", "ankle_angle", "mtp_angle", "clav_elevation",
                                       "arm_flex", "elbow_flex", "wrist_flex")}


def partner(name):
    return name[:-2] + {"_r": "_l", "_l": "_r"}[name[-2:]] if name[-2:] in ("_r", "_l") else name


# ------------------------------------------------------------------------------------------------
# mass

def test_de_leva_mass_fractions_sum_to_one():
    for sex in SEXES:
        T = A.DE_LEVA[sex]
        parts = T["head"][1] + T["upt"][1] + T["mpt"][1] + T["lpt"][1] + 2 * sum(T[p][1] for p in LIMB_PARTS)
        assert parts == pytest.approx(1.0, abs=2e-4)   # the published table rounds to 99.99 % (female)
        # the three trunk parts make up the whole trunk
        assert T["upt"][1] + T["mpt"][1] + T["lpt"][1] == pytest.approx(T["trunk"][1], abs=1e-4)


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("sex", SEXES)
@pytest.mark.parametrize("backpack", [0.0, 20.0])
def test_total_mass_is_subject_mass_plus_backpack(model, sex, backpack):
    for mass in (52.0, 75.0, 96.0):
        sk = build_skeleton(model, 1.75, mass, sex, backpack)
        expected = mass + backpack
        # de Leva's fractions sum to 1 up to the table's rounding (1e-4 of body mass)
        assert sk.total_mass == pytest.approx(expected, abs=2e-4 * mass)
        assert sum(s.mass for s in sk.segments) == pytest.approx(sk.total_mass, rel=1e-13)
        assert all(l.mass >= 0 for l in sk.links)
        assert any(s.name == "backpack" for s in sk.segments) == (backpack > 0)


@pytest.mark.parametrize("model", MODELS)
def test_link_mass_properties_are_the_merged_segments(model):
    """Each link's (mass, COM, inertia) is the rigid union of the segments attached to it."""
    sk = skeleton(model, "male", 20.0)
    for i, L in enumerate(sk.links):
        segs = [s for s in sk.segments if s.link == i and s.mass > 0]
        m = sum(s.mass for s in segs)
        assert L.mass == pytest.approx(m, rel=1e-13, abs=1e-15)
        if not segs:
            continue
        cs = [s.X_link_seg[:3, :3] @ s.com + s.X_link_seg[:3, 3] for s in segs]
        c = sum(s.mass * ci for s, ci in zip(segs, cs)) / m
        np.testing.assert_allclose(L.com, c, atol=1e-13)
        I = np.zeros((3, 3))
        for s, ci in zip(segs, cs):
            R = s.X_link_seg[:3, :3]
            d = ci - c
            I += R @ s.inertia @ R.T + s.mass * (d @ d * np.eye(3) - np.outer(d, d))
        np.testing.assert_allclose(L.inertia, I, atol=1e-12)


def test_mass_scaling_is_linear():
    a, b = build_skeleton("full55", 1.75, 60.0), build_skeleton("full55", 1.75, 90.0)
    for la, lb in zip(a.links, b.links):
        assert lb.mass == pytest.approx(1.5 * la.mass, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(lb.inertia, 1.5 * la.inertia, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(lb.com, la.com, atol=1e-14)
        np.testing.assert_allclose(lb.X_origin, la.X_origin, atol=0)


def test_height_scaling_scales_geometry():
    a, b = build_skeleton("full55", 1.60, 70.0), build_skeleton("full55", 2.00, 70.0)
    for sa, sb in zip(a.segments, b.segments):
        assert sb.length == pytest.approx(1.25 * sa.length, rel=1e-12)
    for la, lb in zip(a.links, b.links):
        np.testing.assert_allclose(lb.X_origin[:3, 3], 1.25 * la.X_origin[:3, 3], atol=1e-14)


# ------------------------------------------------------------------------------------------------
# DOFs

@pytest.mark.parametrize("model, n", [("lower26", 26), ("full55", 55)])
def test_dof_count_and_names(model, n):
    sk = skeleton(model)
    assert sk.nq == n == len(sk.links)
    names = sk.dof_names
    assert len(set(names)) == n
    assert names[:6] == ["pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation"]
    expected = LOWER26_NAMES + (FULL55_EXTRA if model == "full55" else [])
    assert sorted(names) == sorted(expected)
    assert sk.actuated_dof_names == names[6:]
    np.testing.assert_array_equal(sk.actuated, np.arange(6, n))
    assert [l.kind for l in sk.links].count("prismatic") == 3
    assert all(l.kind == "prismatic" for l in sk.links[:3])
    for i, nm in enumerate(names):
        assert sk.index(nm) == i


def test_full55_extends_lower26():
    lo, full = skeleton("lower26"), skeleton("full55")
    assert full.dof_names[:26] == lo.dof_names
    for a, b in zip(lo.links, full.links[:26]):
        assert a.parent == b.parent and a.kind == b.kind
        np.testing.assert_allclose(a.X_origin, b.X_origin, atol=0)
    assert full.total_mass == pytest.approx(lo.total_mass, rel=1e-13)


@pytest.mark.parametrize("model", MODELS)
def test_tree_is_topologically_ordered(model):
    sk = skeleton(model)
    assert sk.links[0].parent == -1
    for i, L in enumerate(sk.links[1:], start=1):
        assert 0 <= L.parent < i


def test_invalid_arguments():
    with pytest.raises(ValueError):
        build_skeleton("full49")
    with pytest.raises(ValueError):
        build_skeleton("lower26", sex="other")


# ------------------------------------------------------------------------------------------------
# neutral standing posture

@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("sex", SEXES)
def test_neutral_standing(model, sex):
    sk = skeleton(model, sex)
    seg = {s.name: s for s in sk.segments}
    ty = seg["femur_r"].length + seg["tibia_r"].length + sk.feet["right"].ankle_height
    lo, hi = sk.links[1].lower, sk.links[1].upper
    assert lo < ty < hi                                     # the standing pelvis height is admissible
    q = neutral_q(sk, ty)
    Rs, ps = poses(model, q, sex)
    soles = []
    for side in ("right", "left"):
        ft = sk.feet[side]
        sole = ps[ft.link][1] - ft.ankle_height
        soles.append(sole)
        assert sole == pytest.approx(0.0, abs=1e-12)       # legs straight down: sole on the ground
        for name in (f"calcn_{side[0]}", f"toes_{side[0]}"):  # heel/ball and toe tips on the ground
            R, p = segment_pose(sk, Rs, ps, seg[name])
            assert (p + R @ seg[name].tip)[1] == pytest.approx(0.0, abs=1e-12)
    assert soles[0] == pytest.approx(soles[1], abs=1e-14)
    hip_r = ps[sk.index("hip_flexion_r")]
    hip_l = ps[sk.index("hip_flexion_l")]
    assert hip_r[2] > 0 > hip_l[2]                           # z to the runner's right
    assert hip_r[2] == pytest.approx(-hip_l[2], abs=1e-14)
    R, p = segment_pose(sk, Rs, ps, seg["head"])
    head_com, head_top = p + R @ seg["head"].com, p + R @ seg["head"].tip
    assert head_com[1] > hip_r[1] + 0.3
    assert abs(head_com[0]) < 1e-12 and abs(head_com[2]) < 1e-12
    # the stacked de Leva lengths give roughly the stature (within 6 %)
    assert 0.94 < head_top[1] / sk.subject.height_m < 1.06
    # COM over the feet, at the midline, around the pelvis
    c = sum(L.mass * (ps[i] + Rs[i] @ L.com) for i, L in enumerate(sk.links)) / sk.total_mass
    assert abs(c[2]) < 1e-12
    assert 0.45 * sk.subject.height_m < c[1] < 0.65 * sk.subject.height_m


@pytest.mark.parametrize("model", MODELS)
def test_segment_frames_parallel_to_world_at_q0(model):
    sk = skeleton(model, "male", 20.0)
    Rs, ps = poses(model, neutral_q(sk, 0.9), "male", 20.0)
    for s in sk.segments:
        R, _ = segment_pose(sk, Rs, ps, s)
        if model == "lower26" and s.name.startswith(("forearm", "hand")):
            # rigid arms: elbow flexed 90 deg, the forearm and hand point forward
            np.testing.assert_allclose(R, rot([0, 0, 1], math.pi / 2), atol=1e-12, err_msg=s.name)
            np.testing.assert_allclose(R @ s.tip / np.linalg.norm(s.tip), [1, 0, 0], atol=1e-12)
        else:
            np.testing.assert_allclose(R, np.eye(3), atol=1e-12, err_msg=s.name)
    for ft in sk.feet.values():
        np.testing.assert_allclose(Rs[ft.link] @ ft.X_link_seg[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(Rs[ft.toes_link] @ ft.X_toes_link_seg[:3, :3], np.eye(3), atol=1e-12)
    for R in Rs:  # every link frame is a proper rotation
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_anatomical_sign_conventions(model):
    """Hip and knee flexion, ankle dorsiflexion, trunk extension positive (module docstring)."""
    sk = skeleton(model)
    seg = {s.name: s for s in sk.segments}

    def world(segname, point, **angles):
        q = neutral_q(sk, 1.0)
        for k, v in angles.items():
            q[sk.index(k)] = v
        Rs, ps = poses(model, q)
        R, p = segment_pose(sk, Rs, ps, seg[segname])
        return p + R @ point

    for s in "rl":
        knee0 = world(f"femur_{s}", seg[f"femur_{s}"].tip)
        assert world(f"femur_{s}", seg[f"femur_{s}"].tip, **{f"hip_flexion_{s}": 0.5})[0] > knee0[0] + 0.1
        ank0 = world(f"tibia_{s}", seg[f"tibia_{s}"].tip)
        assert world(f"tibia_{s}", seg[f"tibia_{s}"].tip, **{f"knee_angle_{s}": 0.5})[0] < ank0[0] - 0.1
        toe0 = world(f"calcn_{s}", seg[f"calcn_{s}"].tip)
        assert world(f"calcn_{s}", seg[f"calcn_{s}"].tip, **{f"ankle_angle_{s}": 0.3})[1] > toe0[1] + 0.02
    top0 = world("thorax", seg["thorax"].tip)
    assert world("thorax", seg["thorax"].tip, lumbar_extension=0.3)[0] < top0[0] - 0.02


# ------------------------------------------------------------------------------------------------
# mirror symmetry

@pytest.mark.parametrize("model", MODELS)
def test_mirror_is_an_involution_and_swaps_sides(model, rng):
    sk = skeleton(model)
    q = rng.standard_normal(sk.nq)
    np.testing.assert_array_equal(sk.mirror(sk.mirror(q)), q)
    names = sk.dof_names
    for i, nm in enumerate(names):
        assert names[sk.mirror_index[i]] == partner(nm)
    assert set(np.abs(sk.mirror_sign)) == {1.0}


@pytest.mark.parametrize("model", MODELS)
def test_mirrored_posture_is_the_mirror_image(model, rng):
    """Right-side segments with q are the reflection (z -> -z) of the left-side ones with mirror(q):
    COM and tip positions reflect, segment orientations conjugate by S = diag(1, 1, -1)."""
    sk = skeleton(model, "male", 20.0)
    by_name = {s.name: s for s in sk.segments}
    for _ in range(3):
        q = 0.5 * rng.standard_normal(sk.nq)
        q[1] += 1.0
        Rs, ps = poses(model, q, "male", 20.0)
        Rm, pm = poses(model, sk.mirror(q), "male", 20.0)
        for s in sk.segments:
            t = by_name[partner(s.name)]
            R, p = segment_pose(sk, Rs, ps, s)
            R2, p2 = segment_pose(sk, Rm, pm, t)
            np.testing.assert_allclose(p2 + R2 @ t.com, S_MIRROR @ (p + R @ s.com), atol=1e-12, err_msg=s.name)
            np.testing.assert_allclose(p2 + R2 @ t.tip, S_MIRROR @ (p + R @ s.tip), atol=1e-12, err_msg=s.name)
            np.testing.assert_allclose(R2, S_MIRROR @ R @ S_MIRROR, atol=1e-12, err_msg=s.name)
            # mirror-image mass properties
            assert t.mass == s.mass
            np.testing.assert_allclose(t.inertia, S_MIRROR @ s.inertia @ S_MIRROR, atol=1e-15)
            np.testing.assert_allclose(t.com, S_MIRROR @ s.com, atol=1e-15)
            np.testing.assert_allclose(t.tip, S_MIRROR @ s.tip, atol=1e-15)


# ------------------------------------------------------------------------------------------------
# mass properties and limits

def inertia_ok(I, tol=1e-12):
    np.testing.assert_allclose(I, I.T, atol=1e-15)
    w = np.linalg.eigvalsh(I)
    assert w[0] > 0
    a, b, c = w
    assert a + b >= c * (1 - tol)  # triangle inequality of the principal moments


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("sex", SEXES)
def test_inertia_tensors_physical(model, sex):
    sk = skeleton(model, sex, 20.0)
    for L in sk.links:
        if L.mass > 0:
            inertia_ok(L.inertia)
        else:
            np.testing.assert_array_equal(L.inertia, 0)
    for s in sk.segments:
        inertia_ok(s.inertia)


@pytest.mark.parametrize("model", MODELS)
def test_joint_limits_admit_neutral_standing(model):
    sk = skeleton(model)
    for L in sk.links:
        if L.kind == "revolute":
            assert math.isfinite(L.lower) and math.isfinite(L.upper), L.name
            assert L.lower < L.upper, L.name
            assert L.lower <= 0.0 <= L.upper, L.name
            assert L.upper - L.lower <= 2 * math.pi
    assert sk.links[sk.index("knee_angle_r")].lower == 0.0      # no hyperextension
    assert sk.links[sk.index("pelvis_tx")].lower == -np.inf
    np.testing.assert_array_equal(sk.lower(), [l.lower for l in sk.links])
    np.testing.assert_array_equal(sk.upper(), [l.upper for l in sk.links])
    # left and right limits are the same (mirror-image postures are equally admissible)
    for i in range(sk.nq):
        j = sk.mirror_index[i]
        if sk.mirror_sign[i] > 0:
            assert (sk.links[i].lower, sk.links[i].upper) == (sk.links[j].lower, sk.links[j].upper)
        else:
            assert (sk.links[i].lower, sk.links[i].upper) == (-sk.links[j].upper, -sk.links[j].lower)


# ------------------------------------------------------------------------------------------------
# URDF export

@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("backpack", [0.0, 20.0])
def test_urdf_loads_in_pinocchio(model, backpack):
    sk = skeleton(model, "female", backpack)
    m, perm = pin_model(sk)
    assert m.nq == m.nv == sk.nq
    assert set(list(m.names)[1:]) == set(sk.dof_names)
    assert sorted(perm) == list(range(sk.nq))
    assert sum(m.inertias[j].mass for j in range(1, m.njoints)) == pytest.approx(sk.total_mass, rel=1e-12)
    for i, L in enumerate(sk.links):
        jid = m.getJointId(L.name)
        assert m.joints[jid].shortname() == ("JointModelPZ" if L.kind == "prismatic" else "JointModelRZ")
        parent = m.names[m.parents[jid]]
        assert parent == ("universe" if L.parent < 0 else sk.links[L.parent].name)
        np.testing.assert_allclose(m.jointPlacements[jid].homogeneous, L.X_origin, atol=1e-12, err_msg=L.name)
        Ip = m.inertias[jid]
        assert Ip.mass == pytest.approx(L.mass, rel=1e-13, abs=1e-15)
        if L.mass > 0:
            np.testing.assert_allclose(Ip.lever, L.com, atol=1e-13)
            np.testing.assert_allclose(Ip.inertia, L.inertia, atol=1e-13)
        iq = m.idx_qs[jid]
        if math.isfinite(L.lower):
            assert m.lowerPositionLimit[iq] == pytest.approx(L.lower, abs=1e-12)
            assert m.upperPositionLimit[iq] == pytest.approx(L.upper, abs=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_urdf_xml_structure(model):
    sk = skeleton(model)
    root = ET.fromstring(to_urdf(sk))
    assert root.tag == "robot"
    joints = root.findall("joint")
    links = {l.get("name"): l for l in root.findall("link")}
    assert [j.get("name") for j in joints] == sk.dof_names
    assert len(links) == sk.nq + 1 and "world" in links
    for j, L in zip(joints, sk.links):
        assert j.get("type") == L.kind
        assert j.find("child").get("link") == f"{L.name}_link"
        assert j.find("parent").get("link") == ("world" if L.parent < 0 else f"{sk.links[L.parent].name}_link")
        assert [float(v) for v in j.find("axis").get("xyz").split()] == [0, 0, 1]
        inert = links[f"{L.name}_link"].find("inertial")
        if L.mass > 0:
            assert float(inert.find("mass").get("value")) == L.mass
            xyz = [float(v) for v in inert.find("origin").get("xyz").split()]
            np.testing.assert_array_equal(xyz, L.com)
        else:
            assert inert is None


# ------------------------------------------------------------------------------------------------
# Denavit-Hartenberg rows

def Rz(t):
    return rot([0, 0, 1], t)


def Rx(a):
    return rot([1, 0, 0], a)


@pytest.mark.parametrize("model", MODELS)
def test_dh_rows(model):
    sk = skeleton(model)
    rows = sk.dh_rows()
    assert [r["dof"] for r in rows] == sk.dof_names
    by = {r["dof"]: r for r in rows}
    for nm in ("hip_adduction_r", "hip_rotation_r", "hip_adduction_l", "lumbar_bending", "subtalar_angle_r"):
        assert "theta0" in by[nm] and "alpha" in by[nm]
    for r, L in zip(rows, sk.links):
        assert r["kind"] == L.kind
        if r["dof"] not in GROUP_FIRST:
            assert "theta0" in r, r["dof"]                 # in-group rows are pure DH
        if "theta0" in r:
            assert r["d"] == 0.0 and r["a"] == 0.0
            np.testing.assert_allclose(Rz(r["theta0"]) @ Rx(r["alpha"]), L.X_origin[:3, :3], atol=1e-12)
            np.testing.assert_allclose(L.X_origin[:3, 3], 0, atol=0)
            # x_i is the common normal z_{i-1} x z_i (axes expressed in the row's parent frame)
            n = np.cross([0, 0, 1], L.X_origin[:3, 2])
            if np.linalg.norm(n) > 1e-9:
                np.testing.assert_allclose(L.X_origin[:3, 0], n / np.linalg.norm(n), atol=1e-12)
        else:
            np.testing.assert_array_equal(np.array(r["fixed"]), L.X_origin)


# ------------------------------------------------------------------------------------------------
# rolling sole (solver.contact)

class _FastSole:
    """The sole with ``contact_numeric`` compiled once (the library builds a Function per call)."""

    def __init__(self, so):
        a = ca.SX.sym("a")
        self._f = ca.Function("c", [a], [ca.vertcat(*so.contact(a))])
        self._so = so

    def __getattr__(self, name):
        return getattr(self._so, name)

    def contact_numeric(self, alpha):
        return np.array(self._f(alpha)).ravel()


@pytest.fixture(scope="module")
def sole():
    ft = skeleton("lower26").feet["right"]
    so = Sole(ft.ankle_height, ft.heel_x, ft.ball_x)
    for a in (-0.5, 0.0, 0.3):  # the compiled copy is the library's own contact_numeric
        np.testing.assert_array_equal(_FastSole(so).contact_numeric(a), so.contact_numeric(a))
    return _FastSole(so), ft


def test_sole_contact_at_zero_pitch(sole):
    so, ft = sole
    cx, cy, s = so.contact_numeric(0.0)
    assert cy == pytest.approx(-ft.ankle_height, abs=1e-15)
    assert s == 0.0
    assert ft.heel_x < cx < ft.ball_x


def test_sole_reaches_heel_and_ball_at_reference_pitch(sole):
    so, ft = sole
    assert so.contact_numeric(contact.ALPHA_REF)[0] == pytest.approx(ft.heel_x + contact.HEEL_MARGIN, abs=1e-12)
    assert so.contact_numeric(-contact.ALPHA_REF)[0] == pytest.approx(ft.ball_x, abs=1e-12)


def test_sole_contact_moves_back_as_toes_rise(sole):
    so, _ = sole
    alphas = np.linspace(-0.9, 0.9, 181)
    c = np.array([so.contact_numeric(a) for a in alphas])
    assert np.all(np.diff(c[:, 0]) < 0)          # contact x moves backward (towards the heel)
    assert np.all(np.diff(c[:, 2]) > 0)          # rolled arc length increases
    # an odd arc length and an even profile: rho is even in alpha
    np.testing.assert_allclose(c[::-1, 2], -c[:, 2], atol=1e-14)
    np.testing.assert_allclose(c[::-1, 1], c[:, 1], atol=1e-14)


def test_sole_rolls_without_slip(sole):
    """dc/dalpha = rho(alpha) (-cos alpha, sin alpha) and ds/dalpha = rho: the material point at the
    contact has zero velocity when the foot rolls."""
    so, _ = sole
    h = 1e-5
    for a in np.linspace(-0.8, 0.8, 33):
        dc = (so.contact_numeric(a + h) - so.contact_numeric(a - h)) / (2 * h)
        rho = so.rho(float(a))
        assert rho > 0
        np.testing.assert_allclose(dc[:2], rho * np.array([-math.cos(a), math.sin(a)]), atol=1e-6)
        assert dc[2] == pytest.approx(rho, abs=1e-6)


def test_sole_rho_positive_and_shaped(sole):
    so, _ = sole
    psi = np.linspace(-1.5, 1.5, 301)
    r = so.rho(psi)
    assert np.all(r > 0)
    assert so.r_mid > contact.R_END
    assert so.rho(0.0) == pytest.approx(so.r_mid)
    assert np.argmax(r) == 150
    # casadi path agrees with the numpy path
    x = ca.SX.sym("x")
    f = ca.Function("rho", [x], [so.rho(x)])
    np.testing.assert_allclose([float(f(p)) for p in psi[::25]], r[::25], rtol=1e-14)


def test_sole_contact_is_the_lowest_point(sole):
    """At pitch alpha (foot frame rotated by alpha about z) the contact c(alpha) is the lowest point of
    the sole curve: convexity of the profile and a downward outward normal."""
    so, _ = sole
    betas = np.linspace(-1.0, 1.0, 201)
    curve = np.array([so.contact_numeric(b)[:2] for b in betas])
    for a in np.linspace(-0.8, 0.8, 17):
        R = rot([0, 0, 1], a)[:2, :2]
        y = (curve @ R.T)[:, 1]
        ya = (R @ so.contact_numeric(a)[:2])[1]
        assert np.all(y >= ya - 1e-12)
