"""Exports (web/exports) checked by independent readers: OpenSim 4.6 (model, .mot, ExternalLoads, its
inverse dynamics), Pinocchio (URDF, forward kinematics, RNEA), the ``bvh`` parser, Python's csv module.

The results come from real, deliberately short solves (3 L-BFGS iterations): unconverged iterates
whose support samples still satisfy the URDF's equations of motion exactly (tests/test_solve.py).
Joint moments are compared with the result's ``tau`` where the result's own physics is exact:

* at *loaded* samples (a foot with a CoP): the ground wrench is fully given by GRF, CoP, free moment;
* at samples with no foot in contact: ``tau`` is the inverse dynamics of the motion with no ground
  force (joint moments exact, the six global residuals are not zero because the iterate is not
  converged -- there OpenSim's residuals must equal Pinocchio's).

Not compared: contact samples without a CoP (normal force <= 1e-6 body weights in an unconverged
iterate, or the touchdown instant).  The result carries no moment for them, so no export can
reproduce the stance-rooted ``tau`` there.
"""
from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from runpredict.cli import main as cli_main
from solver.model import GRAVITY
from web.exports import FORMATS, ExportError, export, load_result
from web.exports._result import stride
from web.exports.bvh import to_bvh
from web.exports.csv import to_csv
from web.exports.opensim import FILES, to_opensim_zip

PRESETS = ("paper-normal", "paper-backpack", "paper-fullbody")
TRANSLATIONS = {"pelvis_tx", "pelvis_ty", "pelvis_tz"}


@pytest.fixture(scope="session")
def solved(tmp_path_factory, short_solve):
    """name -> (path of the result JSON, result dict); each preset solved once per session (~5-80 s;
    conftest's ``short_solve``, which the playback tests share)."""
    cache, root = {}, tmp_path_factory.mktemp("results")

    def get(name):
        if name not in cache:
            path = root / f"{name}.json"
            path.write_text(json.dumps(short_solve(name)))
            cache[name] = (path, json.loads(path.read_text()))
        return cache[name]
    return get


@pytest.fixture(scope="session", params=PRESETS)
def any_result(request, solved):
    return solved(request.param)


@pytest.fixture(scope="session")
def normal(solved):
    return solved("paper-normal")


# --------------------------------------------------------------------------------------------------
# independent references

class PinReference:
    """Pinocchio on the result's URDF: link poses by DOF name and generalized forces in DOF order."""

    def __init__(self, urdf_or_path, names, from_file=False):
        import pinocchio as pin
        self.pin = pin
        self.m = pin.buildModelFromUrdf(str(urdf_or_path)) if from_file else pin.buildModelFromXML(urdf_or_path)
        self.m.gravity.linear = np.array(GRAVITY, float)
        self.d = self.m.createData()
        self.names = list(names)
        self.perm = np.array([self.names.index(n) for n in list(self.m.names)[1:]])

    def link_poses(self, q) -> dict:
        self.pin.forwardKinematics(self.m, self.d, np.asarray(q)[self.perm])
        return {n: self.d.oMi[self.m.getJointId(n)].homogeneous.copy() for n in self.names}

    def rnea(self, q, qd, qdd) -> np.ndarray:
        out = np.empty(len(self.names))
        out[self.perm] = self.pin.rnea(self.m, self.d, q[self.perm], qd[self.perm], qdd[self.perm])
        return out


def solver_link_poses(result):
    """q -> {dof: 4x4 world pose of its link} by the solver's CasADi kinematics, skeleton rebuilt from
    the result's subject."""
    import casadi as ca
    from solver.dynamics import link_poses
    from solver.model import build_skeleton
    sub = result["model"]["subject"]
    sk = build_skeleton(result["model"]["name"], sub["height_m"], sub["mass_kg"], sub["sex"], sub["backpack_kg"])
    assert sk.dof_names == result["model"]["dof_names"]
    q = ca.SX.sym("q", sk.nq)
    Rs, ps = link_poses(sk, q)
    f = ca.Function("fk", [q], Rs + ps)

    def poses(qv):
        out = f(qv)
        X = {}
        for i, n in enumerate(sk.dof_names):
            X[n] = np.eye(4)
            X[n][:3, :3], X[n][:3, 3] = np.array(out[i]), np.array(out[sk.nq + i]).ravel()
        return X
    return poses


def segment_world(result, X_links) -> dict:
    return {s["name"]: X_links[s["link"]] @ np.array(s["pose_in_link"]) for s in result["model"]["segments"]}


def comparable_samples(st):
    """Loaded (a CoP exists) or no contact at all: the result's tau is exact there (module docstring)."""
    loaded = st.loaded("right") | st.loaded("left")
    free = ~(st.contact["right"] | st.contact["left"])
    return loaded, free


# --------------------------------------------------------------------------------------------------
# OpenSim (read in a separate process: tests/opensim_probe.py says why)

PROBE = Path(__file__).with_name("opensim_probe.py")


@pytest.fixture(scope="session")
def opensim_view(solved, tmp_path_factory):
    """name -> (unpacked export folder, what OpenSim computed on it); one probe process per preset."""
    cache = {}

    def get(name):
        if name not in cache:
            path, result = solved(name)
            folder = tmp_path_factory.mktemp(f"opensim-{name}")
            with zipfile.ZipFile(io.BytesIO(to_opensim_zip(result))) as z:
                assert sorted(z.namelist()) == sorted(FILES)
                z.extractall(folder)
            out = folder / "probe.json"
            run = subprocess.run([sys.executable, str(PROBE), str(folder), str(path), str(out)],
                                 capture_output=True, text=True, timeout=300)
            assert run.returncode == 0, run.stderr[-3000:]
            cache[name] = (folder, json.loads(out.read_text()))
        return cache[name]
    return get


@pytest.fixture(scope="session", params=PRESETS)
def any_opensim(request, solved, opensim_view):
    return solved(request.param)[1], opensim_view(request.param)[1]


@pytest.mark.slow
def test_osim_model_has_the_solvers_dofs_limits_segments_and_masses(any_opensim):
    result, osim = any_opensim
    m = result["model"]
    assert sorted(osim["coordinates"]) == sorted(m["dof_names"])
    for n, (lo, hi) in m["joint_limits_rad"].items():
        assert osim["coordinates"][n][:2] == pytest.approx([lo, hi], abs=1e-12)
        assert osim["coordinates"][n][2] is True  # rotational
    assert not any(osim["coordinates"][n][2] for n in TRANSLATIONS)
    assert osim["total_mass_kg"] == pytest.approx(m["total_mass_kg"], rel=1e-12)
    for s in m["segments"]:
        b = osim["bodies"][s["name"]]
        I = np.array(s["inertia_kgm2"])
        assert b["mass"] == pytest.approx(s["mass_kg"], rel=1e-12)
        assert b["com"] == pytest.approx(s["com_m"], abs=1e-12)
        assert b["moments"] == pytest.approx(np.diag(I), abs=1e-12)
        assert b["products"] == pytest.approx([I[0, 1], I[0, 2], I[1, 2]], abs=1e-12)
    extra = set(osim["bodies"]) - {s["name"] for s in m["segments"]}
    assert extra == ({"clav_protraction_r_link", "clav_protraction_l_link"} if m["name"] == "full55" else set())
    assert all(osim["bodies"][n]["mass"] == 0 for n in extra)  # massless joint bodies
    assert osim["gravity"] == pytest.approx(list(GRAVITY))


@pytest.mark.slow
def test_osim_body_poses_are_the_solvers_forward_kinematics(any_opensim):
    """kinematics.mot read back by OpenSim (degrees -> radians) is the stride's q; with it, every
    segment's ground pose in OpenSim equals Pinocchio's forward kinematics of the URDF at every sample
    and the solver's own at a few (measured <= 2e-15 m and in the rotation matrices; tolerance 1e-12)."""
    result, osim = any_opensim
    st = stride(result)
    kin = osim["kinematics"]
    assert np.allclose(kin["time"], st.time_s, rtol=0, atol=1e-12)
    q_mot = np.array(kin["data"])[:, [kin["labels"].index(n) for n in st.dof_names]]
    assert np.allclose(q_mot, st.q, rtol=0, atol=1e-12)
    ref = PinReference(result["model"]["urdf"], st.dof_names)
    for k in range(st.n):
        for name, X in segment_world(result, ref.link_poses(st.q[k])).items():
            assert np.allclose(osim["poses"][k][name], X, rtol=0, atol=1e-12), (name, k)
    # and the solver's own forward kinematics (solver.dynamics.link_poses) at a few samples
    fk = solver_link_poses(result)
    for k in (0, st.n // 3, st.n // 2 + 5, st.n - 1):
        for name, X in segment_world(result, fk(st.q[k])).items():
            assert np.allclose(osim["poses"][k][name], X, rtol=0, atol=1e-12), (name, k)


@pytest.mark.slow
def test_opensim_inverse_dynamics_reproduces_the_predicted_torques(any_opensim):
    """OpenSim's InverseDynamicsSolver on the export (model.osim, q from kinematics.mot, loads from
    external_loads.xml + grf.mot; qd, qdd exact from the result) against the result's tau.

    Tolerance 1e-8 body weights x 1 m (7e-6 N m at 75 kg): both sides are exact recursive dynamics of
    the same rigid bodies in double precision, only rounding differs (measured <= 2e-11 N m on torques
    up to 6,500 N m).  At flight samples the six global residuals must equal Pinocchio's RNEA on the
    URDF (the iterate is not converged, so they are not zero)."""
    result, osim = any_opensim
    st = stride(result)
    G = np.array(osim["generalized_forces"])
    tol = 1e-8 * result["model"]["total_mass_kg"] * 9.81
    ref = PinReference(result["model"]["urdf"], st.dof_names)
    loaded, free = comparable_samples(st)
    assert loaded.sum() >= 20 and free.sum() >= 10
    assert st.loaded("left").sum() >= 10  # the mirrored step, loaded through the left foot
    ok = loaded | free
    assert np.allclose(G[ok, 6:], st.tau[ok], rtol=0, atol=tol)
    assert np.abs(G[loaded, :6]).max() < tol
    for k in np.where(free)[0]:
        assert np.allclose(G[k, :6], ref.rnea(st.q[k], st.qd[k], st.qdd[k])[:6], rtol=0, atol=tol), k


@pytest.mark.slow
def test_opensim_inverse_dynamics_tool_runs_on_the_setup_file(solved, opensim_view):
    """The user's workflow: InverseDynamicsTool on setup_inverse_dynamics.xml.  The tool differentiates
    the .mot coordinates with its own splines (not the exact qd, qdd), so compare where the stride is
    smooth: loaded samples at least 8 samples (64 ms) from the stride's ends and from the step boundary,
    where this unconverged iterate's velocities jump.  Tolerance 20 % of the peak |tau|: the spline
    differentiation error depends on how smooth the truncated iterate is (measured 0.05 % on one
    3-iteration iterate, 10 % on another); a load on the wrong foot or with the wrong sign is off by
    ~100 %.  The exact check (states from the result, 1e-8) is test_opensim_inverse_dynamics_reproduces_the_predicted_torques."""
    result = solved("paper-normal")[1]
    tool = opensim_view("paper-normal")[1]["id_tool"]
    st = stride(result)
    assert tool["ok"] and np.allclose(tool["time"], st.time_s, atol=1e-12)
    labels = tool["labels"]
    G = np.array(tool["data"])[:, [labels.index(n + ("_force" if n in TRANSLATIONS else "_moment"))
                                   for n in st.dof_names]]
    k = np.arange(st.n)
    boundary = (st.n - 1) // 2
    smooth = (k >= 8) & (k <= st.n - 9) & (np.abs(k - boundary) >= 8)
    for side in ("right", "left"):
        ok = st.loaded(side) & smooth
        assert ok.sum() >= 15
        assert np.abs(G[ok, 6:] - st.tau[ok]).max() < 0.2 * np.abs(st.tau).max()


@pytest.mark.slow
def test_grf_mot_and_external_loads_describe_the_ground_reaction(solved, opensim_view):
    result = solved("paper-normal")[1]
    osim = opensim_view("paper-normal")[1]
    grf = osim["grf"]
    st = stride(result)
    labels, data = grf["labels"], np.array(grf["data"])
    assert np.allclose(grf["time"], st.time_s, atol=1e-12)
    for side, s in (("right", "r"), ("left", "l")):
        ld = st.loaded(side)
        F = data[:, [labels.index(f"ground_force_{s}_v{c}") for c in "xyz"]]
        P = data[:, [labels.index(f"ground_force_{s}_p{c}") for c in "xyz"]]
        T = data[:, [labels.index(f"ground_torque_{s}_{c}") for c in "xyz"]]
        assert np.array_equal(F[ld], st.grf_n[side][ld]) and np.all(F[~ld] == 0)
        assert np.array_equal(P[ld], st.cop_m[side][ld]) and np.all(np.isfinite(P))
        assert np.all(T[:, [0, 2]] == 0) and np.array_equal(T[ld, 1], st.free_moment_nm[side][ld])
    forces = sorted((f["body"], f["force_frame"], f["point_frame"]) for f in osim["external_forces"])
    assert forces == [("calcn_l", "ground", "ground"), ("calcn_r", "ground", "ground")]


# --------------------------------------------------------------------------------------------------
# BVH

def _bvh_world(b, frame, scale):
    """World 4x4 of every joint from a parsed BVH (own implementation of the format: world_child =
    world_parent · T(offset) · R(channels in listed order, intrinsic))."""
    axes = {"X": np.eye(3)[0], "Y": np.eye(3)[1], "Z": np.eye(3)[2]}
    from web.exports._tree import rot
    out = {}
    for name in b.get_joints_names():
        chans = b.joint_channels(name)
        vals = b.frame_joint_channels(frame, name, chans)
        X = np.eye(4)
        X[:3, 3] = np.array(b.joint_offset(name)) / scale
        M = np.eye(4)
        for c, v in zip(chans, vals):
            if c.endswith("position"):
                M[:3, 3] += axes[c[0]] * v / scale
        R = np.eye(3)
        for c, v in zip(chans, vals):
            if c.endswith("rotation"):
                R = R @ rot(axes[c[0]], math.radians(v))
        M[:3, :3] = R
        parent = b.joint_parent(name)
        Xp = np.eye(4) if parent is None else out[parent.name]
        out[name] = Xp @ X @ M
    return out


@pytest.mark.slow
@pytest.mark.parametrize("rate", ["samples", 120.0])
def test_bvh_parses_back_and_reproduces_the_solvers_kinematics(any_result, rate):
    """Parsed with the ``bvh`` package: joint names, channels, frame count and time; then every joint's
    world pose rebuilt from the BVH equals Pinocchio's forward kinematics of the URDF.  At the sample
    rate (125 fps for paper-normal) the frames are the stride's samples; at 120 fps q is interpolated by scipy's
    CubicHermiteSpline from q and qd (the documented resampling).  Tolerance 1e-6 m and 1e-6 in the
    rotation matrices: the file carries 6 decimals (1e-8 m in cm, 1e-6 degrees)."""
    from bvh import Bvh
    from scipy.interpolate import CubicHermiteSpline
    _, result = any_result
    st = stride(result)
    fps = 1 / (st.time_s[1] - st.time_s[0]) if rate == "samples" else rate
    b = Bvh(to_bvh(result, fps=fps, unit="cm"))
    names = b.get_joints_names()
    segs = [s["name"] for s in result["model"]["segments"]]
    assert names[0] == "pelvis" and set(segs) <= set(names)
    assert set(names) - set(segs) == ({"clav_protraction_r_link", "clav_protraction_l_link"}
                                      if result["model"]["name"] == "full55" else set())
    assert b.joint_channels("pelvis") == ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                                          "Yrotation"]
    assert all(b.joint_channels(n) == ["Zrotation", "Xrotation", "Yrotation"] for n in names[1:])
    T = st.time_s[-1] - st.time_s[0]
    assert b.nframes == math.floor(T * fps + 1e-9) + 1 == len(b.frames)
    assert b.frame_time == pytest.approx(1 / fps, abs=1e-8)
    ref = PinReference(result["model"]["urdf"], st.dof_names)
    spline = CubicHermiteSpline(st.time_s, st.q, st.qd, axis=0)
    for f in np.linspace(0, b.nframes - 1, 9).astype(int):
        t = st.time_s[0] + f / fps
        q = spline(t)
        if rate == "samples":
            k = int(round(t / (st.time_s[1] - st.time_s[0])))
            assert abs(st.time_s[k] - t) < 1e-12
            q = st.q[k]
        W = _bvh_world(b, f, 100.0)
        for name, X in segment_world(result, ref.link_poses(q)).items():
            assert np.allclose(W[name][:3, 3], X[:3, 3], rtol=0, atol=1e-6), (name, f)
            assert np.allclose(W[name][:3, :3], X[:3, :3], rtol=0, atol=1e-6), (name, f)


@pytest.mark.slow
def test_bvh_channels_are_the_solver_angles_for_anatomical_joints(normal):
    """Z-X-Y channels of the hips, knees and spine are the solver's DOF in degrees (left-side axes are
    mirrored: adduction and rotation change sign; the knee flexes about -z)."""
    from bvh import Bvh
    _, result = normal
    st = stride(result)
    b = Bvh(to_bvh(result, fps=1 / (st.time_s[1] - st.time_s[0])))
    deg = lambda n: np.degrees(st.q[:, st.dof_names.index(n)])
    expect = {"femur_r": [deg("hip_flexion_r"), deg("hip_adduction_r"), deg("hip_rotation_r")],
              "femur_l": [deg("hip_flexion_l"), -deg("hip_adduction_l"), -deg("hip_rotation_l")],
              "tibia_r": [-deg("knee_angle_r"), 0 * deg("knee_angle_r"), 0 * deg("knee_angle_r")],
              "abdomen": [deg("lumbar_extension"), deg("lumbar_bending"), deg("lumbar_rotation")],
              "thorax": [deg("thoracic_extension"), deg("thoracic_bending"), deg("thoracic_rotation")]}
    assert b.nframes == st.n
    for joint, (z, x, y) in expect.items():
        got = np.array(b.frames_joint_channels(joint, ["Zrotation", "Xrotation", "Yrotation"]), float)
        assert np.allclose(got, np.column_stack([z, x, y]), rtol=0, atol=2e-6), joint


# --------------------------------------------------------------------------------------------------
# CSV and URDF

@pytest.mark.slow
def test_csv_is_one_wide_table_with_units(normal):
    _, result = normal
    st = stride(result)
    rows = list(csv.reader(io.StringIO(to_csv(result))))
    head, body = rows[0], rows[1:]
    assert len(body) == st.n and all(len(r) == len(head) for r in body)
    m = result["model"]
    rot = set(m["dof_names"]) - TRANSLATIONS
    expect = (["time_s"] + [f"q_{n}_{'deg' if n in rot else 'm'}" for n in m["dof_names"]]
              + [f"tau_{n}_Nm" for n in m["actuated_dof_names"]])
    for side in ("right", "left"):
        expect += [f"grf_{side}_{c}_N" for c in "xyz"] + [f"cop_{side}_{c}_m" for c in "xyz"] + [f"free_moment_{side}_Nm"]
    assert head == expect
    col = lambda name: [r[head.index(name)] for r in body]
    num = lambda name: np.array([float(x) if x else np.nan for x in col(name)])
    assert np.array_equal(num("time_s"), st.time_s)
    for i, n in enumerate(m["dof_names"]):
        v = num(f"q_{n}_{'deg' if n in rot else 'm'}")
        assert np.allclose(np.radians(v) if n in rot else v, st.q[:, i], rtol=1e-15, atol=1e-15)
    for i, n in enumerate(m["actuated_dof_names"]):
        assert np.array_equal(num(f"tau_{n}_Nm"), st.tau[:, i])
    for side in ("right", "left"):
        c, ld = st.contact[side], st.loaded(side)
        assert [x == "" for x in col(f"grf_{side}_y_N")] == list(~c)
        assert [x == "" for x in col(f"cop_{side}_x_m")] == list(~ld)
        assert np.array_equal(num(f"grf_{side}_y_N")[c], st.grf_n[side][c, 1])
        assert np.array_equal(num(f"cop_{side}_z_m")[ld], st.cop_m[side][ld, 2])
    assert st.contact["right"].any() and st.contact["left"].any() and (~st.contact["right"]).any()


@pytest.mark.slow
def test_urdf_export_loads_in_pinocchio_and_obeys_the_result(normal, tmp_path):
    """runpredict export urdf writes a file Pinocchio loads, whose RNEA with the reported right-foot
    GRF/CoP/free moment gives the result's tau at the loaded samples of the first step."""
    path, result = normal
    out = tmp_path / "model.urdf"
    assert cli_main(["export", "urdf", str(path), "--out", str(out)]) == 0
    st = stride(result)
    ref = PinReference(out, st.dof_names, from_file=True)
    assert sorted(list(ref.m.names)[1:]) == sorted(st.dof_names)
    assert sum(ref.m.inertias[i].mass for i in range(ref.m.njoints)) == pytest.approx(
        result["model"]["total_mass_kg"], rel=1e-12)
    pin = ref.pin
    W = result["model"]["total_mass_kg"] * 9.81
    checked = 0
    for k in np.where(st.loaded("right"))[0]:
        qp = st.q[k][ref.perm]
        pin.forwardKinematics(ref.m, ref.d, qp)
        F = st.grf_n["right"][k]
        M_O = np.cross(st.cop_m["right"][k], F) + np.array([0, st.free_moment_nm["right"][k], 0])
        fext = pin.StdVec_Force()
        for _ in range(ref.m.njoints):
            fext.append(pin.Force.Zero())
        jid = ref.m.getJointId("subtalar_angle_r")
        fext[jid] = ref.d.oMi[jid].actInv(pin.Force(F, M_O))
        g = np.empty(len(st.dof_names))
        g[ref.perm] = pin.rnea(ref.m, ref.d, qp, st.qd[k][ref.perm], st.qdd[k][ref.perm], fext)
        assert np.allclose(g[6:], st.tau[k], rtol=0, atol=1e-8 * W)
        checked += 1
    assert checked >= 10


# --------------------------------------------------------------------------------------------------
# command line and errors

@pytest.mark.slow
@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_cli_export_writes_each_format(fmt, normal, tmp_path):
    path, result = normal
    out = tmp_path / f"x{FORMATS[fmt].suffix}"
    assert cli_main(["export", fmt, str(path), "--out", str(out)]) == 0
    assert out.read_bytes() == export(result, fmt)


def test_cli_export_missing_or_invalid_result_exits_2(tmp_path, capsys):
    cases = {"missing.json": None, "not-json.json": "{\"model\": ", "empty.json": "{}",
             "no-stride.json": json.dumps({"model": {"urdf": "<robot/>", "dof_names": [], "actuated_dof_names": [],
                                                     "segments": [{"name": "calcn_r"}, {"name": "calcn_l"}]}})}
    expect = {"missing.json": "not found", "not-json.json": "not valid JSON", "empty.json": "'model.urdf'",
              "no-stride.json": "'stride.time_s'"}
    for name, text in cases.items():
        if text is not None:
            (tmp_path / name).write_text(text)
        out = tmp_path / "out.csv"
        assert cli_main(["export", "csv", str(tmp_path / name), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert expect[name] in err and not out.exists(), (name, err)


@pytest.mark.slow
def test_export_errors_name_the_field(normal):
    _, result = normal
    broken = json.loads(json.dumps(result))
    broken["stride"]["q"] = broken["stride"]["q"][:-1]
    with pytest.raises(ExportError, match="'stride.q' has"):
        export(broken, "csv")
    with pytest.raises(ExportError, match="unknown export format"):
        export(result, "fbx")
    with pytest.raises(ExportError, match="fps"):
        to_bvh(result, fps=0)
    with pytest.raises(ExportError, match="takes no option fps"):
        export(result, "csv", fps=30)
    assert export(result, "bvh", fps=50.0, unit="m") == to_bvh(result, fps=50.0, unit="m").encode()
    with pytest.raises(ExportError, match="not found"):
        load_result("/nonexistent/result.json")
