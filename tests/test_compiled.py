"""Compiled node derivatives (solver.compiled): the cache key is the code, and the compiled derivatives
are CasADi's own (the NLP's Jacobian and Hessian, and Ipopt's iterates, are the same)."""
import casadi as ca
import numpy as np
import pytest

from solver import compiled
from solver.ocp import Transcription
from solver.problem import RunningProblem, SolverOptions
from solver.solve import solve

COARSE = dict(n_ctrl_support=5, n_ctrl_flight=5, n_support_nodes=8)


def _problem(mode, preset="paper-normal", **fields):
    opts = {**COARSE, **fields.pop("options", {}), "compiled": mode}
    return RunningProblem.preset(preset, options=SolverOptions(**opts), **fields)


def _built(mode, **fields):
    tr = Transcription(_problem(mode, **fields))
    out = tr.build()
    return tr, out


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RUNPREDICT_CACHE_DIR", str(tmp_path))
    return tmp_path


def test_cache_key_follows_the_node_functions(cache):
    """The key changes with what the node functions contain (the body, the model) and not with what
    they do not (speed and step timing, the sampling grid): a speed sweep of one subject reuses one
    compilation, another subject cannot load a library built for different segment parameters."""
    base = _built("cached")[0]
    assert base.compiled_used is False and len(base.compiled_key) == 32
    assert _built("cached", speed_mps=3.0, step_length_m=1.1)[0].compiled_key == base.compiled_key
    assert _built("cached", options={"n_samples": 61})[0].compiled_key == base.compiled_key
    for other in ({"height_m": 1.60}, {"mass_kg": 60.0}, {"backpack_kg": 10.0}, {"sex": "female"}):
        assert _built("cached", **other)[0].compiled_key != base.compiled_key, other
    assert _built("never")[0].compiled_key is None


def test_compile_functions_builds_once_and_checks(cache):
    x = ca.SX.sym("x", 3)
    f = ca.Function("toy_jac", [x], [ca.jacobian(ca.sin(x) * x[0], x)])
    got = compiled.compile_functions("k" * 32, [f])
    lib = cache / "compiled" / ("k" * 32) / "toy_jac.so"
    assert lib.is_file()
    compiled.check(got["toy_jac"], f)                     # same values as the virtual machine
    mtime = lib.stat().st_mtime_ns
    again = compiled.compile_functions("k" * 32, [f])     # found in the cache: not rebuilt
    assert lib.stat().st_mtime_ns == mtime
    xv = np.array([0.3, -1.2, 2.0])
    assert np.allclose(np.array(again["toy_jac"](xv)), np.array(f(xv)), rtol=1e-15, atol=0)
    g = ca.Function("toy_jac", [x], [ca.jacobian(ca.cos(x) * x[0], x)])
    with pytest.raises(RuntimeError, match="differs from CasADi"):
        compiled.check(got["toy_jac"], g)


def test_unreadable_library_is_not_used(cache):
    """A truncated or foreign file in the cache is a miss (the virtual machine runs), never a crash."""
    tr, _ = _built("cached")
    d = cache / "compiled" / tr.compiled_key
    d.mkdir(parents=True)
    for g in ("sup_kin", "sup_dyn", "sup_geo", "fl_kin", "fl_dyn"):
        for s in ("jac", "hess"):
            (d / f"{g}_{s}.so").write_bytes(b"not a shared library")
    tr2, _ = _built("cached")
    assert tr2.compiled_key == tr.compiled_key and tr2.compiled_used is False


@pytest.mark.slow
def test_compiled_derivatives_are_casadis(cache):
    """Compile (about a minute on 2 cores), then: the NLP's gradient, Jacobian and Lagrangian Hessian
    from the compiled node functions equal the virtual machine's, and Ipopt takes the same steps."""
    tr_c, (nlp, lbx, ubx, lbg, ubg, _, d_c) = _built("compile")
    assert tr_c.compiled_used is True
    assert len(list((cache / "compiled" / tr_c.compiled_key).glob("*.so"))) == 10
    tr_v, (_, _, _, _, _, _, d_v) = _built("never")
    assert tr_v.compiled_used is False
    rng = np.random.default_rng(7)
    x = tr_v.lift(tr_v.initial_guess())
    lam = rng.standard_normal(nlp["g"].numel())
    for name, args in (("jac_g", (x, [])), ("grad_f", (x, [])), ("hess_lag", (x, [], 0.7, lam))):
        a, b = ([np.array(v.full()) for v in (o if isinstance(o, (tuple, list)) else [o])]
                for o in (d_c[name](*args), d_v[name](*args)))
        for u, v in zip(a, b):
            assert np.max(np.abs(u - v), initial=0) <= 1e-12 * max(1.0, np.max(np.abs(v), initial=0)), name
    # a few Ipopt iterations each way: the same iterates
    runs = [solve(_problem(m, options={"max_iter": 6})) for m in ("cached", "never")]
    assert [r.data["solver"]["compiled"]["used"] for r in runs] == [True, False]
    assert runs[0].data["solver"]["compiled"]["key"] == tr_c.compiled_key
    assert runs[0].iterations == runs[1].iterations
    assert runs[0].objective == pytest.approx(runs[1].objective, rel=1e-9)
    qa, qb = (np.array(r.data["trajectory"]["q"]) for r in runs)
    assert np.max(np.abs(qa - qb)) < 1e-8
