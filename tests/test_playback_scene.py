"""web.playback.scene without a browser: what a frame of the playback sends to the client.

viser's client applies node poses (position / orientation messages) in the frame in which they arrive,
but props updates (``batched_positions``, arrow ``points``, ...) through a React re-render one rendered
frame later; in software rendering that frame is 0.3-0.5 s of motion, and a body moved by props
trailed its backpack.  So: everything of the runner moves by poses, and the poses are the result's
forward kinematics at that time."""
from __future__ import annotations

import numpy as np
import pytest
from viser import _messages

from web.playback.motion import Motion
from web.playback.scene import GHOST, RUNNER, RunnerNodes, add_ground
from web.playback.server import quiet_viser_server


@pytest.fixture(scope="module")
def result(short_solve):
    return short_solve("paper-backpack")   # solved once per session (conftest), a copy of its JSON


@pytest.fixture
def server():
    s = quiet_viser_server("127.0.0.1", 0)
    yield s
    s.stop()


def record(scene):
    sent = []
    queue = scene._queue_scene_message

    def spy(msg):
        sent.append(msg)
        queue(msg)
    scene._queue_scene_message = spy
    return sent


@pytest.mark.parametrize("ghost", [False, True])
def test_a_frame_moves_the_runner_by_poses_only_and_poses_are_the_fk_at_that_time(result, server, ghost):
    m = Motion(result, n_strides=3)
    add_ground(server.scene, m)
    r = RunnerNodes(server.scene, m, prefix=GHOST if ghost else RUNNER, ghost=ghost)
    sent = record(server.scene)
    names = [sh.name for sh in m.shapes if sh.kind == "ellipsoid"]
    for t in (0.37 * m.T, 1.61 * m.T, 2.9 * m.T):
        sent.clear()
        with server.atomic():
            r.set_time(t)
        props = [x for x in sent if isinstance(x, _messages.SceneNodeUpdateMessage)]
        for x in props:  # only an arrow's length (in its own frame) and a label's text go as props
            assert (x.name.endswith("/arrow") and set(x.updates) == {"points"}) or \
                (x.name.endswith("_label") and set(x.updates) <= {"text"}), (x.name, set(x.updates))
        pos = {x.name: np.asarray(x.position) for x in sent if isinstance(x, _messages.SetPositionMessage)}
        rot = {x.name: np.asarray(x.wxyz) for x in sent if isinstance(x, _messages.SetOrientationMessage)}
        want_p, want_q, _, _ = m.shape_instances(m.segment_poses(m.q_at(t)))
        prefix = GHOST if ghost else RUNNER
        for n, p_, q_ in zip(names, want_p, want_q):
            key = f"{prefix}/segments/{n}"
            assert np.allclose(pos[key], p_, atol=1e-6), n
            assert np.allclose(rot[key], q_, atol=1e-6) or np.allclose(rot[key], -q_, atol=1e-6), n
        bp, _, _, _ = m.shape_instances(m.segment_poses(m.q_at(t)), "box")
        assert np.allclose(pos[f"{prefix}/backpack"], bp[0], atol=1e-6)   # the pack from the same pose
        if not ghost:
            assert np.allclose(pos[f"{RUNNER}/com"], m.com_at(t), atol=1e-6)
            arrows = m.grf_arrows(t)
            for s in ("right", "left"):
                if arrows[s] is not None:  # the arrow's frame sits at the CoP
                    assert np.allclose(pos[f"{RUNNER}/grf_{s}"], arrows[s][0], atol=1e-6)


def test_grf_arrow_frame_points_along_the_force(result, server):
    from scipy.spatial.transform import Rotation
    m = Motion(result, n_strides=1)
    add_ground(server.scene, m)
    r = RunnerNodes(server.scene, m)
    checked = 0
    for t in m.t[:-1]:
        r.set_time(float(t))
        for s, a in m.grf_arrows(float(t)).items():
            if a is None:
                assert not r.grf[s].visible
                continue
            assert r.grf[s].visible
            w, x, y, z = r.grf[s].wxyz
            L = float(r.grf_arrow[s].points[0, 1, 0])
            tip = Rotation.from_quat([x, y, z, w]).apply([L, 0.0, 0.0]) + r.grf[s].position
            assert np.allclose(tip, a[1], atol=1e-5)
            checked += 1
    assert checked > 0
