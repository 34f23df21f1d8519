"""Tests for solver.gait (Chung et al. 2007 eqs. 28-29, made physical)."""
import math

import numpy as np
import pytest

from solver import gait
from solver.gait import (GaitError, GaitTiming, HEIGHT_RANGE_M, LEVEL_RANGE,
                         MAX_FLIGHT_FRACTION, MIN_FLIGHT_TIME_S, MIN_SUPPORT_TIME_S,
                         SPEED_RANGE_MPS, STEP_FREQUENCY_RANGE_SPM, flight_time_s,
                         gait_timing, step_length_m)

LEVELS = np.linspace(LEVEL_RANGE[0], LEVEL_RANGE[1], 9)
SF_GRID = np.linspace(STEP_FREQUENCY_RANGE_SPM[0], STEP_FREQUENCY_RANGE_SPM[1], 2201)


# Independent transcription of eq. 29 as printed in the paper.
def printed_29a(sf, level=0.0):
    return -0.675e-3 - (0.15e-3 + level) * sf + 0.542e-5 * sf ** 2


def printed_29b(sf, level=0.0):
    return -8.925 + (0.131 + level) * sf - 0.623e-3 * sf ** 2 + 0.979e-6 * sf ** 3


# --- eq. 28 -----------------------------------------------------------------
@pytest.mark.parametrize("speed, height, level, expected", [
    (2.0, 1.8, 0.0, 0.1394 + 0.00465 * 120),            # 0.6974 m
    (2.0, 1.8, 0.001, 0.1394 + 0.00565 * 120),          # 0.8174 m
    (3.0, 1.8, -0.001, 0.1394 + 0.00365 * 180),         # 0.7964 m
    (3.0, 1.458, 0.0, 0.1394 + 0.00465 * 180 * 0.9),    # sqrt(1.458/1.8) = 0.9
    (5.0, 1.8, 0.0, 1.5344),
])
def test_eq28_hand_values(speed, height, level, expected):
    assert step_length_m(speed, height, level) == pytest.approx(expected, rel=1e-12)


def test_eq28_monotone_in_speed_height_level():
    assert step_length_m(4, 1.8) > step_length_m(3, 1.8)
    assert step_length_m(3, 2.0) > step_length_m(3, 1.6)
    assert step_length_m(3, 1.8, 0.001) > step_length_m(3, 1.8, -0.001)


# --- eq. 29 -------------------------------------------------------------------
def test_printed_formula_is_really_broken():
    """Documents why the module departs from the paper."""
    assert printed_29a(150, 0.001) == pytest.approx(-0.051225)
    jump = printed_29b(180) - printed_29a(180)
    assert jump == pytest.approx(0.031395, abs=1e-9)
    assert printed_29b(180, 0.001) - printed_29a(180, 0.001) == pytest.approx(jump + 0.36)


def test_flight_strictly_positive_dense_grid_every_level():
    for level in LEVELS:
        ft = np.array([flight_time_s(sf, level) for sf in SF_GRID])
        assert np.all(np.isfinite(ft))
        assert np.all(ft >= MIN_FLIGHT_TIME_S)
        assert np.all(ft < 0.2)


def test_level_kept_only_in_eq28():
    for sf in (120, 150, 180, 200, 230):
        ref = flight_time_s(sf, 0.0)
        for level in LEVELS:
            assert flight_time_s(sf, level) == ref
    # expertise still changes timing through the step length / frequency
    a, b = gait_timing(3.0, 1.8, 0.0), gait_timing(3.0, 1.8, 0.001)
    assert b.step_length_m > a.step_length_m
    assert b.flight_time_s != a.flight_time_s


def test_29a_branch_is_the_printed_equation_at_level_zero():
    for sf in SF_GRID[SF_GRID <= 180]:
        assert flight_time_s(sf) == pytest.approx(printed_29a(sf), abs=1e-15)


def test_29b_branch_differs_from_printed_by_an_affine_correction():
    sf = np.linspace(181, 230, 50)
    diff = np.array([flight_time_s(s) - printed_29b(s) for s in sf])
    assert np.allclose(np.diff(diff, 2), 0.0, atol=1e-11)
    assert np.max(np.abs(diff)) < 0.036  # correction stays small


def test_continuity_at_180():
    for h in (1e-7, 1e-8, 1e-10):  # |f(180+h) - f(180-h)| ~ 2h*0.0018 + jump
        assert abs(flight_time_s(180 - h) - flight_time_s(180 + h)) < 1e-9
    assert flight_time_s(180) == pytest.approx(printed_29a(180), abs=1e-15)


def test_slope_continuity_at_180():
    h = 1e-4
    left = (flight_time_s(180) - flight_time_s(180 - h)) / h
    right = (flight_time_s(180 + h) - flight_time_s(180)) / h
    slope_29a = -0.15e-3 + 2 * 0.542e-5 * 180
    assert left == pytest.approx(slope_29a, abs=1e-6)
    assert right == pytest.approx(slope_29a, abs=1e-6)
    # the uncorrected printed branches would differ by ~7.8e-5 s/(step/min)
    printed_right = (printed_29b(180 + h) - printed_29b(180)) / h
    assert abs(printed_right - slope_29a) > 5e-5


# --- presets and identities -----------------------------------------------------
@pytest.mark.parametrize("speed, sl, cadence", [(2.0, 0.8, 150.0), (1.8, 0.6, 180.0)])
def test_paper_presets(speed, sl, cadence):
    t = gait_timing(speed, 1.8, step_length_m=sl)
    assert t.cadence_steps_per_min == pytest.approx(cadence)
    assert t.step_length_source == "user" and t.flight_time_source == "bruderlin-calvert"
    assert t.support_time_s >= MIN_SUPPORT_TIME_S and t.flight_time_s >= MIN_FLIGHT_TIME_S
    assert t.flight_time_s / t.step_time_s <= MAX_FLIGHT_FRACTION
    assert t.flight_time_s == pytest.approx(printed_29a(cadence), abs=1e-12)


def _box():
    for v in np.linspace(*SPEED_RANGE_MPS, 23):
        for h in np.linspace(*HEIGHT_RANGE_M, 5):
            for level in LEVELS:
                yield float(v), float(h), float(level)


def test_identities_and_validity_over_admitted_box():
    n_ok = 0
    for v, h, level in _box():
        try:
            t = gait_timing(v, h, level)
        except GaitError as e:  # only poor runners at high speed leave eq. 29's range
            assert e.field == "step_frequency_spm" and e.value > 230 and level < 0
            continue
        n_ok += 1
        vals = [x for x in t.to_dict().values() if isinstance(x, float)]
        assert all(math.isfinite(x) for x in vals)
        assert t.step_time_s * t.speed_mps == pytest.approx(t.step_length_m, rel=1e-12)
        assert t.support_time_s + t.flight_time_s == pytest.approx(t.step_time_s, rel=1e-12)
        assert t.cadence_steps_per_min == pytest.approx(60 / t.step_time_s, rel=1e-12)
        assert t.support_time_s >= MIN_SUPPORT_TIME_S
        assert t.flight_time_s >= MIN_FLIGHT_TIME_S
        assert t.flight_time_s <= MAX_FLIGHT_FRACTION * t.step_time_s
        assert t.step_length_source == t.flight_time_source == "bruderlin-calvert"
    assert n_ok > 0.8 * 23 * 5 * 9


def test_contact_time_decreases_with_speed():
    speeds = np.linspace(*SPEED_RANGE_MPS, 200)
    for h in (1.4, 1.8, 2.1):
        for level in LEVELS:
            contact = []
            for v in speeds:
                try:
                    contact.append(gait_timing(float(v), h, float(level)).support_time_s)
                except GaitError:
                    break  # cadence > 230: all faster speeds are rejected too
            assert len(contact) >= 2
            assert np.all(np.diff(contact) < 0)


def test_matches_running_data_for_skilled_runner():
    for v in (3.0, 3.5, 4.0):
        t = gait_timing(v, 1.8, 0.001)
        assert 0.08 <= t.flight_time_s <= 0.13
        assert 0.2 <= t.support_time_s <= 0.3
        assert 0.2 <= t.flight_time_s / t.step_time_s <= 0.45
    slow = gait_timing(2.0, 1.8, 0.0)
    assert 0.2 <= slow.flight_time_s / slow.step_time_s <= 0.45


def test_user_overrides_and_to_dict():
    t = gait_timing(3.0, 1.8, step_length_m=1.1, flight_time_s=0.1)
    assert (t.step_length_source, t.flight_time_source) == ("user", "user")
    assert t.flight_time_s == 0.1 and t.step_length_m == 1.1
    assert t.support_time_s == pytest.approx(1.1 / 3.0 - 0.1)
    d = t.to_dict()
    assert set(d) == {f for f in GaitTiming.__dataclass_fields__}
    with pytest.raises(Exception):
        t.speed_mps = 1.0  # frozen


# --- rejections ----------------------------------------------------------------
def _raises(field, fn, *numbers):
    with pytest.raises(GaitError) as ei:
        fn()
    e = ei.value
    assert isinstance(e, ValueError)
    assert e.field == field and field in str(e)
    assert len(e.allowed) == 2 and e.allowed[0] <= e.allowed[1]
    for s in numbers:
        assert s in str(e), (s, str(e))
    return e


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(bad):
    _raises("speed_mps", lambda: gait_timing(bad, 1.8), "1.5 .. 7")
    _raises("height_m", lambda: gait_timing(3.0, bad), "1.4 .. 2.1")
    _raises("level", lambda: gait_timing(3.0, 1.8, bad), "-0.001 .. 0.001")
    _raises("step_length_m", lambda: gait_timing(3.0, 1.8, step_length_m=bad))
    _raises("flight_time_s", lambda: gait_timing(3.0, 1.8, flight_time_s=bad), "0.02 ..")
    _raises("step_frequency_spm", lambda: flight_time_s(bad), "120 .. 230")
    _raises("speed_mps", lambda: step_length_m(bad, 1.8), "1.5 .. 7")


def test_non_number_rejected():
    _raises("height_m", lambda: gait_timing(3.0, "tall"), "1.4 .. 2.1")


def test_out_of_range_inputs():
    e = _raises("speed_mps", lambda: gait_timing(8.0, 1.8), "8", "1.5 .. 7")
    assert e.value == 8.0 and e.allowed == SPEED_RANGE_MPS
    _raises("speed_mps", lambda: gait_timing(1.0, 1.8), "1.5 .. 7")
    _raises("height_m", lambda: step_length_m(3.0, 2.5), "2.5", "1.4 .. 2.1")
    _raises("level", lambda: gait_timing(3.0, 1.8, 0.002), "0.002", "-0.001 .. 0.001")
    _raises("level", lambda: flight_time_s(150, -0.01), "-0.001 .. 0.001")
    _raises("step_frequency_spm", lambda: flight_time_s(100), "100", "120 .. 230")
    _raises("step_frequency_spm", lambda: flight_time_s(240), "240", "120 .. 230")


def test_formula_cadence_outside_range():
    # poor runner at 4 m/s: eq. 28 gives 1.015 m -> 236 steps/min > 230
    e = _raises("step_frequency_spm", lambda: gait_timing(4.0, 1.8, -0.001), "120 .. 230")
    assert e.value == pytest.approx(240 / (0.1394 + 0.00365 * 240))


def test_user_step_length_rejected():
    # 2 m/s: 120..230 steps/min <=> 0.5217 .. 1 m
    _raises("step_length_m", lambda: gait_timing(2.0, 1.8, step_length_m=1.2), "1.2", "0.5217 .. 1")
    _raises("step_length_m", lambda: gait_timing(2.0, 1.8, step_length_m=0.4), "0.5217 .. 1")
    _raises("step_length_m", lambda: gait_timing(2.0, 1.8, step_length_m=-0.8))


def test_user_flight_rejected():
    # step 0.8 m at 2 m/s: step time 0.4 s -> flight 0.02 .. min(0.24, 0.3) s
    _raises("flight_time_s", lambda: gait_timing(2.0, 1.8, step_length_m=0.8, flight_time_s=-0.05),
            "-0.05", "0.02 .. 0.24", "step time 0.4")
    _raises("flight_time_s", lambda: gait_timing(2.0, 1.8, step_length_m=0.8, flight_time_s=0.0),
            "0.02 .. 0.24")
    _raises("flight_time_s", lambda: gait_timing(2.0, 1.8, step_length_m=0.8, flight_time_s=0.01),
            "0.02 .. 0.24")
    # flight fraction 0.7 > 0.6 while support (0.12 s) is still long enough
    _raises("flight_time_s", lambda: gait_timing(2.0, 1.8, step_length_m=0.8, flight_time_s=0.28),
            "0.28", "0.02 .. 0.24", "0.6")


def test_support_too_short_rejected():
    e = _raises("support_time_s",
                lambda: gait_timing(2.0, 1.8, step_length_m=0.8, flight_time_s=0.35),
                "0.05", "0.1 .. 0.38")
    assert e.value == pytest.approx(0.05)


def test_module_constants():
    assert SPEED_RANGE_MPS == (1.5, 7.0) and HEIGHT_RANGE_M == (1.40, 2.10)
    assert LEVEL_RANGE == (-0.001, 0.001)
    lo, hi = STEP_FREQUENCY_RANGE_SPM
    assert lo <= 150 and hi >= 180 and hi == 230
    assert gait.MIN_SUPPORT_TIME_S > 0 and 0 < MIN_FLIGHT_TIME_S < 0.1
