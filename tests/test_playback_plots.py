"""web.playback.plots without a browser, on the result of a real (short, unconverged) solve: the curves
of the chosen joints, and which dropdown entry names a set of joints."""
from __future__ import annotations

import numpy as np
import pytest

from web.playback import plots
from web.playback.motion import Motion


@pytest.fixture(scope="module")
def motion(short_solve):
    return Motion(short_solve("paper-normal"), n_strides=3)   # solved once per session (conftest)


def test_several_joints_each_get_their_curve_and_the_cursor_is_at_the_percent(motion):
    dofs = ["knee_angle_r", "hip_flexion_l", "pelvis_tilt"]
    data, series, title = plots.curves("angles", motion, dofs, 40.0)
    assert title == "Joint angles (deg)" and [s["label"] for s in series] == ["% stride", *dofs, "now"]
    xs, cur = data[0], data[-1]
    (mid,) = np.flatnonzero(cur == 1.0)
    assert xs[mid - 1: mid + 2] == pytest.approx([40.0] * 3)
    inserted = [mid - 1, mid, mid + 1]   # the cursor's three copies of x; the rest are the samples
    assert np.delete(xs, inserted) == pytest.approx(100.0 * motion.t / motion.T)
    for k, d in enumerate(dofs):
        q = np.degrees(motion.st.q[:, motion.st.dof_names.index(d)])
        assert np.delete(data[1 + k], inserted) == pytest.approx(q)
    tdata, tseries, ttitle = plots.curves("torques", motion, dofs, 40.0)
    # pelvis_tilt has no actuator; the others keep their angle colours
    assert ttitle == "Joint torques (N m)" and [s["label"] for s in tseries] == ["% stride", *dofs[:2], "now"]
    assert [s["stroke"] for s in tseries[1:3]] == [s["stroke"] for s in series[1:3]]
    assert len({s["stroke"] for s in series[1:-1]}) == 3
    _, none, _ = plots.curves("angles", motion, [], 40.0)
    assert [s["label"] for s in none] == ["% stride", "(no joint chosen)", "now"]


def test_the_dropdown_entry_for_a_set_of_joints(motion):
    assert plots.CUSTOM == plots.joint_choices(motion)[-1]
    assert plots.choice_for(list(reversed(plots.SPINE)), motion) == plots.FIG14      # a group, any order
    assert plots.choice_for(["knee_angle_l", "knee_angle_r"], motion) == "Knees"
    assert plots.choice_for(["ankle_angle_r"], motion) == "ankle_angle_r"
    assert plots.choice_for(["ankle_angle_r", "knee_angle_l"], motion) == plots.CUSTOM
    assert plots.choice_for([], motion) == plots.CUSTOM
    assert "pelvis_tx" not in plots.joint_choices(motion) and "pelvis_tilt" in plots.joint_choices(motion)
