"""Running step length and step timing (Chung et al. 2007, eqs. 28-29, after
Bruderlin & Calvert 1996), made physically consistent.

Specification
-------------
Units: speed in m/s at the API (eq. 28 uses v in m/min = 60 * speed_mps),
lengths in m, times in s, step frequency sf in steps/min.

* eq. 28 (unchanged):  sl = 0.1394 + (0.00465 + level) * v * sqrt(height / 1.8)
* sf = v / sl (steps/min);  step_time = step_length / speed = 60 / sf
* flight time (eq. 29, modified as below);  support = step_time - flight
* cadence_steps_per_min = 60 / step_time (= sf)

Changes relative to the paper (all numbers at level 0 unless stated):

1. ``level`` is kept ONLY in eq. 28; eq. 29 is evaluated without it.
   The printed terms -level*sf (29a) and +level*sf (29b) are worth
   +-0.12 .. +-0.23 s over sf = 120 .. 230, i.e. 100-200 % of the level-0
   flight time itself (0.059 s at 120, 0.099 s at 150, 0.148 s at 180).
   29a turns negative at sf = 150 for any level > 0.00066 (-0.051 s at
   +0.001), and the two branches carry the term with OPPOSITE signs, so the
   jump at 180 becomes 0.0314 + 360*level s (0.39 s at +0.001).  No single
   rescaling is supported by data (not even its sign), while expertise already
   reaches the flight time through sf: at 3 m/s, 1.8 m, eq. 28 gives
   sf = 184 (level 0) vs 156 (level +0.001), i.e. flight 0.154 vs 0.107 s.
   ``flight_time_s(sf, level)`` still validates ``level`` but ignores it.
2. sf <= 180: eq. 29a exactly as printed (level 0).
3. sf > 180: eq. 29b minus the constant J = 29b(180) - 29a(180) = 0.031395 s
   and minus the slope mismatch D*(sf - 180), D = 29b'(180) - 29a'(180)
   = 7.76e-5 s per step/min.  The curve is then continuous AND C1 at 180
   while keeping 29b's curvature (flight peaks ~0.158 s near 190 steps/min
   and falls to 0.1245 s at 230, the sprint-like plateau); the correction is
   <= 0.0353 s anywhere.  29a itself is not shifted: it covers the paper's
   own cases (150 and 180 steps/min).
4. Validity range sf = 120 .. 230 steps/min instead of "0 .. 230": 29a is
   negative below sf = 31.6 and below 0.02 s (MIN_FLIGHT_TIME_S) under 77;
   120 is below every cadence eq. 28 produces in the admitted box (minimum
   ~131 at 1.5 m/s, 2.10 m, level +0.001) and admits the paper's presets
   (2 m/s & 0.8 m -> 150; 1.8 m/s & 0.6 m -> 180).  At 230 eq. 28 is
   exceeded by "poor" runners (level -0.001) above ~3.3 m/s: rejected.

Resulting formula timings (height 1.8 m; flight / contact / flight fraction):
  level 0:      2 m/s 0.134/0.215/0.38, 3 m/s 0.154/0.171/0.47,
                4 m/s 0.158/0.156/0.50, 7 m/s 0.153/0.145/0.51
  level +0.001: 2 m/s 0.094/0.315/0.23, 3 m/s 0.107/0.278/0.28,
                4 m/s 0.115/0.259/0.31, 7 m/s 0.126/0.233/0.35
Contact time falls and flight rises then plateaus with speed, as in running
data (e.g. ~0.08-0.13 s flight, 0.2-0.3 s contact at 3-4 m/s).  The skilled
end matches those data; at level 0 the paper's regression is on the high side
for flight (already 0.134 s at 172 steps/min, unshifted 29a) -- we do not
re-fit the paper; pass ``flight_time_s`` to override.

Admitted ranges: speed 1.5 .. 7 m/s (slow jog just below the ~2 m/s
walk-run transition, covering the paper's 1.8 and 2 m/s cases, up to
~25 km/h where eq. 28 already gives a 2.1 m step at level 0, the top of
measured sprint step lengths); height 1.40 .. 2.10 m; level -0.001 .. 0.001.
Every step must have flight >= 0.02 s (running needs a real aerial phase),
support >= 0.10 s and flight <= 0.6 * step_time (elite sprinting ~0.55).
User overrides are validated identically; any violation, NaN or inf raises
GaitError naming field, value and allowed range.  No NaN is ever returned.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

SPEED_RANGE_MPS = (1.5, 7.0)
HEIGHT_RANGE_M = (1.40, 2.10)
LEVEL_RANGE = (-0.001, 0.001)
STEP_FREQUENCY_RANGE_SPM = (120.0, 230.0)
MIN_SUPPORT_TIME_S = 0.10
MIN_FLIGHT_TIME_S = 0.02
MAX_FLIGHT_FRACTION = 0.6
BRANCH_SPM = 180.0  # eq. 29a / 29b switch

SOURCE_FORMULA = "bruderlin-calvert"
SOURCE_USER = "user"


def _fmt(x: float) -> str:
    return f"{x:.4g}"


class GaitError(ValueError):
    """Invalid gait input. Attributes: field (str), value (float),
    allowed (tuple[float, float]); the message names all three."""

    def __init__(self, field: str, value: float, allowed: tuple[float, float],
                 unit: str = "", reason: str = "is outside the admitted range",
                 context: str = ""):
        self.field = field
        self.value = float(value)
        self.allowed = (float(allowed[0]), float(allowed[1]))
        u = f" {unit}" if unit else ""
        msg = (f"{field} = {_fmt(self.value)}{u} {reason}: allowed "
               f"{_fmt(self.allowed[0])} .. {_fmt(self.allowed[1])}{u}")
        if context:
            msg += f" ({context})"
        super().__init__(msg)


def _finite(field: str, value, lo: float, hi: float, unit: str, context: str = "") -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise GaitError(field, math.nan, (lo, hi), unit, f"({value!r}) is not a number",
                        context) from None
    if not math.isfinite(x):
        raise GaitError(field, x, (lo, hi), unit, "is not a finite number", context)
    return x


def _check(field: str, value, lo: float, hi: float, unit: str,
           reason: str = "is outside the admitted range", context: str = "") -> float:
    x = _finite(field, value, lo, hi, unit, context)
    if not lo <= x <= hi:
        raise GaitError(field, x, (lo, hi), unit, reason, context)
    return x


# --- eq. 29 as printed, at level 0, and its derivative -----------------------
def _eq29a(sf: float) -> float:
    return -0.675e-3 - 0.15e-3 * sf + 0.542e-5 * sf ** 2


def _eq29a_slope(sf: float) -> float:
    return -0.15e-3 + 2 * 0.542e-5 * sf


def _eq29b(sf: float) -> float:
    return -8.925 + 0.131 * sf - 0.623e-3 * sf ** 2 + 0.979e-6 * sf ** 3


def _eq29b_slope(sf: float) -> float:
    return 0.131 - 2 * 0.623e-3 * sf + 3 * 0.979e-6 * sf ** 2


_JUMP_S = _eq29b(BRANCH_SPM) - _eq29a(BRANCH_SPM)                    # 0.031395 s
_SLOPE_JUMP = _eq29b_slope(BRANCH_SPM) - _eq29a_slope(BRANCH_SPM)    # 7.76e-5 s/spm


def _flight(sf: float) -> float:
    """Modified eq. 29 (no validation): 29a below 180, C1-joined 29b above."""
    if sf <= BRANCH_SPM:
        return _eq29a(sf)
    return _eq29b(sf) - _JUMP_S - _SLOPE_JUMP * (sf - BRANCH_SPM)


def _step_length(speed_mps: float, height_m: float, level: float) -> float:
    """Eq. 28 with v converted to m/min (no validation)."""
    return 0.1394 + (0.00465 + level) * (60.0 * speed_mps) * math.sqrt(height_m / 1.8)


# --- public API ---------------------------------------------------------------
@dataclass(frozen=True)
class GaitTiming:
    speed_mps: float
    step_length_m: float
    step_time_s: float
    support_time_s: float
    flight_time_s: float
    cadence_steps_per_min: float
    step_length_source: str   # "bruderlin-calvert" or "user"
    flight_time_source: str   # "bruderlin-calvert" or "user"

    def to_dict(self) -> dict:
        return asdict(self)


def step_length_m(speed_mps: float, height_m: float, level: float = 0.0) -> float:
    """Eq. 28 step length [m] for speed [m/s], body height [m], expertise level."""
    v = _check("speed_mps", speed_mps, *SPEED_RANGE_MPS, "m/s")
    h = _check("height_m", height_m, *HEIGHT_RANGE_M, "m")
    lvl = _check("level", level, *LEVEL_RANGE, "")
    return _step_length(v, h, lvl)


def flight_time_s(step_frequency_spm: float, level: float = 0.0) -> float:
    """Modified eq. 29 flight time [s]; ``level`` is validated but has no effect
    (see module docstring, change 1)."""
    sf = _check("step_frequency_spm", step_frequency_spm, *STEP_FREQUENCY_RANGE_SPM,
                "steps/min", "is outside the validity range of eq. 29")
    _check("level", level, *LEVEL_RANGE, "")
    return _flight(sf)


def gait_timing(speed_mps: float, height_m: float, level: float = 0.0,
                step_length_m: float | None = None,
                flight_time_s: float | None = None) -> GaitTiming:
    """Full step timing; ``step_length_m`` / ``flight_time_s`` override the
    formulas and are validated the same way."""
    v = _check("speed_mps", speed_mps, *SPEED_RANGE_MPS, "m/s")
    h = _check("height_m", height_m, *HEIGHT_RANGE_M, "m")
    lvl = _check("level", level, *LEVEL_RANGE, "")
    sf_lo, sf_hi = STEP_FREQUENCY_RANGE_SPM

    if step_length_m is None:
        sl, sl_src = _step_length(v, h, lvl), SOURCE_FORMULA
        sf = 60.0 * v / sl
        if not sf_lo <= sf <= sf_hi:
            raise GaitError("step_frequency_spm", sf, STEP_FREQUENCY_RANGE_SPM,
                            "steps/min", "is outside the validity range of eq. 29",
                            f"eq. 28 step length {_fmt(sl)} m at {_fmt(v)} m/s, "
                            f"height {_fmt(h)} m, level {_fmt(lvl)}")
    else:
        sl = _check("step_length_m", step_length_m, 60.0 * v / sf_hi, 60.0 * v / sf_lo,
                    "m", "is not physical at this speed",
                    f"step frequency {_fmt(sf_lo)} .. {_fmt(sf_hi)} steps/min "
                    f"at {_fmt(v)} m/s")
        sl_src = SOURCE_USER
        sf = 60.0 * v / sl

    step_time = sl / v
    flight_hi = min(MAX_FLIGHT_FRACTION * step_time, step_time - MIN_SUPPORT_TIME_S)
    context = (f"for this step: step time {_fmt(step_time)} s, minimum support "
               f"{_fmt(MIN_SUPPORT_TIME_S)} s, max flight fraction "
               f"{_fmt(MAX_FLIGHT_FRACTION)}")
    if flight_time_s is None:
        ft, ft_src = _flight(sf), SOURCE_FORMULA
    else:
        ft = _finite("flight_time_s", flight_time_s, MIN_FLIGHT_TIME_S, flight_hi, "s",
                     context)
        ft_src = SOURCE_USER
    support = step_time - ft
    if support < MIN_SUPPORT_TIME_S:
        raise GaitError("support_time_s", support,
                        (MIN_SUPPORT_TIME_S, step_time - MIN_FLIGHT_TIME_S), "s",
                        "is too short", f"step time {_fmt(step_time)} s - flight time "
                        f"{_fmt(ft)} s")
    # negative / too short / too large a fraction (same checks for both sources)
    _check("flight_time_s", ft, MIN_FLIGHT_TIME_S, flight_hi, "s", "is not physical",
           context)
    return GaitTiming(speed_mps=v, step_length_m=sl, step_time_s=step_time,
                      support_time_s=support, flight_time_s=ft,
                      cadence_steps_per_min=60.0 / step_time,
                      step_length_source=sl_src, flight_time_source=ft_src)
