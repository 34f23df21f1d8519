"""web.playback.motion without a browser, on the result of a real (short, unconverged) solve: what the
playback draws at a time follows the result's own arrays."""
from __future__ import annotations

import numpy as np
import pytest

from web.playback.motion import BW_ARROW_M, G, SIDES, Motion


@pytest.fixture(scope="module")
def result(short_solve):
    return short_solve("paper-normal")   # solved once per session (conftest), a copy of its JSON


def sample_times(m: Motion, k: int = 0):
    return [k * m.T + float(t) for t in m.t]


def test_grf_arrows_only_in_support_and_scaled_in_body_weights(result):
    m = Motion(result, n_strides=2)
    assert m.bw_n == pytest.approx(result["model"]["subject"]["mass_kg"] * G)
    drawn = {s: 0 for s in SIDES}
    for k in range(2):
        for i, t in enumerate(sample_times(m, k)):
            arrows, bw = m.grf_arrows(t), m.grf_bw(t)
            for s in SIDES:
                a = arrows[s]
                if not m.contact[s][i]:
                    assert a is None, (s, i)       # no arrow for a foot in the air
                    continue
                if a is None:
                    continue
                drawn[s] += 1
                f = np.asarray(m.st.grf_n[s][i])
                assert np.allclose(a[1] - a[0], f / m.bw_n * BW_ARROW_M)          # length: BW_ARROW_M per BW
                assert np.linalg.norm(bw[s]) == pytest.approx(np.linalg.norm(f) / m.bw_n)
                assert np.allclose(a[0], m.st.cop_m[s][i] + [k * m.D, 0, 0])      # at the CoP, this stride
    assert drawn["right"] > 0 and drawn["left"] > 0


def test_phase_over_one_stride_follows_the_contact_flags(result):
    m = Motion(result, n_strides=1)
    seen = set()
    for i, t in enumerate(sample_times(m)):
        r, l = bool(m.contact["right"][i]), bool(m.contact["left"][i])
        want = "double support" if r and l else "support right" if r else "support left" if l else "flight"
        assert m.phase(t) == want, (i, t)
        seen.add(want)
    assert {"support right", "support left"} <= seen
    assert m.phase(0.0) == "support right"


def test_footprints_grow_with_the_number_of_strides(result):
    counts = [len(Motion(result, n_strides=n).footprints()[0]) for n in (1, 2, 5)]
    assert counts[0] >= 2 and counts == [counts[0], 2 * counts[0], 5 * counts[0]], counts
    m = Motion(result, n_strides=1)
    m.n_strides = 3                               # changed in place, as the "Strides" slider does
    p3 = m.footprints()[0]
    assert len(p3) == 3 * counts[0]
    assert np.ptp(p3[:, 0]) > 2 * abs(m.D) * 0.9  # spread forward over the strides
    assert np.allclose(p3[:, 1], 0.002)           # on the ground
