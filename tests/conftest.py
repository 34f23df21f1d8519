"""Shared helpers for the model / dynamics / B-spline tests, and results shared by the tests that solve.

Skeletons and compiled CasADi functions are cached per (model, sex, backpack) because building the
``full55`` inverse dynamics symbolically is the expensive part of these tests.  Real solves that several
modules need (the short, unconverged solves of the export and playback tests; paper-normal with linear
stance springs) are solved once per session (:func:`short_solve`, :func:`linear_spring_solve`).
"""
from __future__ import annotations

import atexit
import functools
import hashlib
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

import casadi as ca
import numpy as np
import pytest

from solver.dynamics import inverse_dynamics, link_poses
from solver.model import GRAVITY, build_skeleton
from solver.urdf import to_urdf

# hermetic: the suite never reads (nor fills) the user's cache of compiled node derivatives
# (solver.compiled); tests/test_compiled.py compiles into its own directory
os.environ["RUNPREDICT_CACHE_DIR"] = tempfile.mkdtemp(prefix="runpredict-test-cache-")
os.environ["RUNPREDICT_PRECOMPILE"] = ""   # services started by tests compile nothing unless a test asks


# The node derivatives' C code is a function of the model only (solver.compiled: equal keys, identical code),
# and three tests compile lower26's (tests/test_compiled.py, and a service and a Dask worker machine in
# tests/service/test_precompile.py), ~2 minutes of gcc each.  So ``gcc`` on the PATH of this process and of
# every process the tests start is a wrapper that keeps, for this session only, gcc's output per
# (arguments, source bytes): the first compilation of a source runs gcc, an identical one gets the same
# bytes back.  Everything else (code generation, the lock, the check against the virtual machine,
# loading) runs as without it.  RUNPREDICT_TEST_GCC_CACHE=0 runs gcc every time.
_GCC_WRAPPER = """#!{python} -S
import hashlib, os, shutil, subprocess, sys
REAL, CACHE = {real!r}, {cache!r}
args = sys.argv[1:]
srcs = [a for a in args if a.endswith(".c")]
if len(srcs) != 1 or args.count("-o") != 1 or args.index("-o") == len(args) - 1:
    os.execv(REAL, [REAL, *args])
src, out = srcs[0], args[args.index("-o") + 1]
h = hashlib.sha256()
for a in args:
    h.update((a if a not in (src, out) else "<path>").encode() + b"\\0")
with open(src, "rb") as f:
    h.update(f.read())
hit = os.path.join(CACHE, h.hexdigest())
if os.path.exists(hit):
    shutil.copy(hit, out)
    sys.exit(0)
rc = subprocess.run([REAL, *args]).returncode
if rc == 0:
    tmp = f"{{hit}}.{{os.getpid()}}"
    shutil.copy(out, tmp)
    os.replace(tmp, hit)
sys.exit(rc)
"""


def _install_gcc_cache() -> None:
    real = shutil.which("gcc")
    if os.environ.get("RUNPREDICT_TEST_GCC_CACHE", "1") == "0" or real is None:
        return
    root = Path(tempfile.mkdtemp(prefix="runpredict-test-gcc-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    (root / "out").mkdir()
    (root / "bin").mkdir()
    wrapper = root / "bin" / "gcc"
    wrapper.write_text(_GCC_WRAPPER.format(python=sys.executable, real=real,
                                           cache=str(root / "out")))
    wrapper.chmod(0o755)
    os.environ["PATH"] = str(root / "bin") + os.pathsep + os.environ.get("PATH", "")


_install_gcc_cache()

S_MIRROR = np.diag([1.0, 1.0, -1.0])  # reflection across the sagittal (x-y) plane


@functools.lru_cache(maxsize=None)
def skeleton(model="lower26", sex="male", backpack=0.0, height=1.75, mass=75.0):
    return build_skeleton(model, height_m=height, mass_kg=mass, sex=sex, backpack_kg=backpack)


@functools.lru_cache(maxsize=None)
def id_function(model="lower26", sex="male", backpack=0.0, ext="right"):
    """ca.Function (q, qd, qdd, F, M_O) -> (tau, F_root, M_root); F, M_O the external wrench on the
    calcaneus link of foot ``ext`` (None: no external input, F and M_O are ignored)."""
    sk = skeleton(model, sex, backpack)
    n = sk.nq
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    F, M = ca.SX.sym("F", 3), ca.SX.sym("M", 3)
    external = None if ext is None else {sk.feet[ext].link: (F, M)}
    tau, Fr, Mr = inverse_dynamics(sk, q, qd, qdd, external=external)
    return ca.Function("id", [q, qd, qdd, F, M], [tau, Fr, Mr])


def evaluate_id(f, q, qd, qdd, F=np.zeros(3), M=np.zeros(3)):
    tau, Fr, Mr = f(q, qd, qdd, F, M)
    return np.array(tau).ravel(), np.array(Fr).ravel(), np.array(Mr).ravel()


@functools.lru_cache(maxsize=None)
def pose_function(model="lower26", sex="male", backpack=0.0):
    """ca.Function q -> (R_0..R_{n-1}, p_0..p_{n-1}) world poses of every link."""
    sk = skeleton(model, sex, backpack)
    q = ca.SX.sym("q", sk.nq)
    Rs, ps = link_poses(sk, q)
    return ca.Function("poses", [q], Rs + ps)


def poses(model, q, sex="male", backpack=0.0):
    sk = skeleton(model, sex, backpack)
    out = pose_function(model, sex, backpack)(q)
    n = sk.nq
    return [np.array(r) for r in out[:n]], [np.array(p).ravel() for p in out[n:]]


def segment_pose(sk, Rs, ps, seg):
    """World rotation and origin of an anatomical segment frame."""
    R, p = Rs[seg.link], ps[seg.link]
    X = seg.X_link_seg
    return R @ X[:3, :3], p + R @ X[:3, 3]


def pin_model(sk):
    import pinocchio as pin
    m = pin.buildModelFromXML(to_urdf(sk))
    m.gravity.linear = np.array(GRAVITY, float)
    perm = np.array([sk.dof_names.index(nm) for nm in list(m.names)[1:]])
    return m, perm


def pin_generalized_forces(m, perm, names, q, qd, qdd, ext=None):
    """Pinocchio RNEA in our DOF order.  ``ext = (dof_name, F, M_O)``: a world force F and its moment
    about the world origin M_O applied to the body moved by that DOF's joint."""
    import pinocchio as pin
    d = m.createData()
    qp, vp, ap = q[perm], qd[perm], qdd[perm]
    if ext is None:
        tp = pin.rnea(m, d, qp, vp, ap)
    else:
        dof, F, M_O = ext
        pin.forwardKinematics(m, d, qp)
        fext = pin.StdVec_Force()
        for _ in range(m.njoints):
            fext.append(pin.Force.Zero())
        jid = m.getJointId(dof)
        fext[jid] = d.oMi[jid].actInv(pin.Force(np.asarray(F, float), np.asarray(M_O, float)))
        tp = pin.rnea(m, d, qp, vp, ap, fext)
    out = np.empty(len(names))
    out[perm] = tp
    return out


def result_generalized_forces(result):
    """Per sample of a result's trajectory: Pinocchio's generalized forces on the result's own URDF with
    the reported right-foot GRF, CoP and free moment applied to the right calcaneus."""
    import pinocchio as pin
    m = pin.buildModelFromXML(result["model"]["urdf"])
    m.gravity.linear = np.array(GRAVITY, float)
    names = result["model"]["dof_names"]
    perm = np.array([names.index(nm) for nm in list(m.names)[1:]])
    tr = result["trajectory"]
    q, qd, qdd = (np.array(tr[k]) for k in ("q", "qd", "qdd"))
    F = np.array(tr["grf_n"]["right"])
    for k in range(len(tr["time_s"])):
        cop = tr["cop_m"]["right"][k]
        ext = None
        if cop is not None:
            M_O = np.cross(np.array(cop), F[k]) + np.array([0, tr["free_moment_nm"]["right"][k], 0])
            ext = ("subtalar_angle_r", F[k], M_O)
        yield k, cop is not None, pin_generalized_forces(m, perm, names, q[k], qd[k], qdd[k], ext)


def loaded_samples_obeying_the_urdf(result) -> int:
    """Asserts, at every loaded sample of a result, that Pinocchio on its own URDF with the reported GRF
    and CoP needs no force on the global DOFs beyond the ground's and gives the reported joint torques;
    returns how many samples it checked."""
    W = 9.81 * result["model"]["total_mass_kg"]
    tau = np.array(result["trajectory"]["tau"])
    checked = 0
    for k, loaded, gen in result_generalized_forces(result):
        if loaded:
            assert np.abs(gen[:6]).max() < 1e-7 * W
            assert np.allclose(gen[6:], tau[k], atol=1e-7 * W)
            checked += 1
    return checked


def random_state(rng, n, scale=(0.4, 1.5, 4.0)):
    return (scale[0] * rng.standard_normal(n), scale[1] * rng.standard_normal(n),
            scale[2] * rng.standard_normal(n))


def neutral_q(sk, pelvis_ty=1.0):
    q = np.zeros(sk.nq)
    q[sk.index("pelvis_ty")] = pelvis_ty
    return q


@pytest.fixture
def rng():
    return np.random.default_rng(20240607)


# ---------------------------------------------------------------------------------------------- shared solves
# The options of the export and playback tests' results: real solves, deliberately short (3 L-BFGS
# iterations, unconverged), whose support samples still obey the URDF's equations of motion exactly
SHORT_OPTIONS = {"max_iter": 3, "hessian": "limited-memory"}


@pytest.fixture(scope="session")
def short_solve():
    """preset name -> the result of ``solve`` on the preset with :data:`SHORT_OPTIONS` (~5-80 s each), solved
    once per session for every module that asks; each call returns a fresh copy (the JSON round trip a
    stored result makes), so no test sees another's changes."""
    from solver.problem import RunningProblem
    from solver.solve import solve
    texts = {}

    def get(name: str) -> dict:
        if name not in texts:
            texts[name] = json.dumps(solve(RunningProblem.preset(name, options=SHORT_OPTIONS)).to_dict())
        return json.loads(texts[name])
    return get


@pytest.fixture(scope="session")
def linear_spring_solve():
    """preset name -> ``(Solution, progress reports)`` of the preset with its default options but linear
    stance springs (``stance_spring_limit_knee_deg`` and ``_ankle_deg`` None: the flight continuation
    alone), solved once per session; the progress callback only records (it never stops the solve).
    The Solution is shared: read it, do not change it."""
    from solver.problem import RunningProblem
    from solver.solve import solve
    solved = {}

    def get(name: str):
        if name not in solved:
            p = RunningProblem.preset(name)
            p = p.model_copy(update={"options": p.options.model_copy(
                update={"stance_spring_limit_knee_deg": None, "stance_spring_limit_ankle_deg": None})})
            seen = []
            sol = solve(p, progress=lambda pr: seen.append(pr) and False)
            solved[name] = (sol, seen)
        return solved[name]
    return get


class KneeRange(NamedTuple):
    """Of a result, deg: the right (stance) knee's least and greatest flexion over the right foot's
    contact samples, and the left (swing) knee's greatest flexion over the step."""
    stance_min: float
    stance_max: float
    swing_max: float


def knee_range(result: dict) -> KneeRange:
    tr, names = result["trajectory"], result["model"]["dof_names"]
    q = np.degrees(np.array(tr["q"]))
    stance = q[np.array(tr["contact"]["right"]), names.index("knee_angle_r")]
    return KneeRange(float(stance.min()), float(stance.max()), float(q[:, names.index("knee_angle_l")].max()))
