"""The running problem: a frozen, validated, JSON-round-trippable description of one solve.

``RunningProblem`` is plain data (it crosses process boundaries); the NLP is built from it where it is
solved.  Ranges and why:

* ``height_m`` 1.40-2.10 m and ``speed_mps`` 1.5-7 m/s: the validity box of the gait formulas
  (:mod:`solver.gait`), adult statures and running from a slow jog to a sprint.
* ``mass_kg`` 40-150 kg: adult body masses for which de Leva's proportional segment masses are
  meaningful (BMI ~ 13-50 over the height range).
* ``backpack_kg`` 0-40 kg: military and load-carriage studies go to ~40 kg; running with more is not
  studied and the rigid-pack model stops being sensible.
* solver options are bounded so that a request cannot ask for absurd problem sizes.
"""
from __future__ import annotations

import json
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from . import gait

PRESETS = {
    # The paper's three cases (Chung et al. 2007, Figs. 11-16); default subject 1.75 m, 75 kg, male.
    "paper-normal": dict(model="lower26", speed_mps=2.0, step_length_m=0.8),
    "paper-backpack": dict(model="lower26", speed_mps=1.8, step_length_m=0.6, backpack_kg=10.2),
    "paper-fullbody": dict(model="full55", speed_mps=2.0, step_length_m=0.8, arm_swing=True),
}


class SolverOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @field_validator("running_elbow_flexion_deg")
    @classmethod
    def _elbow_range(cls, v):
        lo, hi = v
        if not (0.0 <= lo < hi <= 150.0):
            raise ValueError(f"running_elbow_flexion_deg must be (low, high) with 0 <= low < high <= 150 "
                             f"(the goniometric elbow range), got {v}")
        return v

    @model_validator(mode="after")
    def _nodes_hold_the_knots(self):
        if (self.support_nodes_on_knots and self.n_support_nodes is not None
                and self.n_support_nodes < self.n_ctrl_support - 2):
            raise ValueError(f"n_support_nodes must be at least n_ctrl_support - 2 = {self.n_ctrl_support - 2} "
                             f"(a node on every knot of the support splines) and at most 201, got "
                             f"{self.n_support_nodes}")
        return self

    n_samples: int = Field(51, ge=51, le=201, description="uniform samples of the step (both ends); "
                           "every sample is a constraint node")
    n_ctrl_support: int = Field(10, ge=5, le=30, description="B-spline control points per DOF, support phase")
    n_ctrl_flight: int = Field(8, ge=5, le=30, description="B-spline control points per DOF, flight phase")
    n_flight_dynamics_nodes: Optional[int] = Field(None, ge=2, le=201, description="flight nodes where the "
                                                   "rotational equations of motion are imposed (null: every "
                                                   "flight sample; fewer leave a residual between them, "
                                                   "reported in checks)")
    flight_continuation: bool = Field(True, description="with flight dynamics at every flight sample: "
                                      "first solve with them at n_ctrl_flight - 2 spread nodes, then the "
                                      "full problem from there (see solver.solve.solve)")
    n_support_nodes: Optional[int] = Field(22, ge=8, le=201, description="contact-inequality/cost nodes "
                                           "in support, on the support splines' knots and splitting each "
                                           "knot interval uniformly (22 with the default 10 control points: "
                                           "3 per knot interval); at least n_ctrl_support - 2, the knots "
                                           "(None: every support sample)")
    support_nodes_on_knots: bool = Field(True, description="the n_support_nodes on the support splines' "
                                         "knots (the default since formulation 2026-12-21.1); false: uniform "
                                         "nodes, the placement before it (full55's linear-spring path uses them)")
    threads: int = Field(1, ge=1, le=64, description="threads evaluating the node functions")
    max_iter: int = Field(1500, ge=1, le=20000)
    max_wall_time_s: float = Field(600.0, gt=0, le=7200)
    tol: float = Field(1e-4, ge=1e-10, le=1e-2, description="Ipopt's tol (scaled KKT error); constraint "
                       "violation is held separately to constr_viol_tol")
    constr_viol_tol: float = Field(1e-7, ge=1e-10, le=1e-3)
    friction_mu: float = Field(0.8, gt=0, le=2.0, description="Coulomb friction (pyramid)")
    cop_band_m: float = Field(0.02, ge=0.0, le=0.1, description="CoP allowed this far fore/aft of the "
                              "rolling contact line (sole compliance)")
    swing_clearance_m: float = Field(
        0.01, ge=0.0, le=0.05, description="mid-swing clearance, m: every point of the swinging foot "
        "(heel, ball, toe tip) stays this high above the ground while the other foot is in support (the "
        "swing's middle, where minimum toe clearance occurs). 0 allows a foot that skims the ground, which "
        "the torque cost prefers (measured on paper-normal: the swing toe at 0 mm at the support nodes, "
        "0.2 mm into the ground between them); walkers keep 1.1-1.9 cm (Winter 1991; Moosabhoy & Gard "
        "2006), runners more. Early swing (after take-off) and late swing (before landing) keep 0")
    yaw_moment_per_newton_m: float = Field(0.02, ge=0.0, le=0.1, description="|free yaw moment| <= this x "
                                           "normal force (ZYM, eqs. 26-27, relaxed from exactly zero)")
    soft_landing: bool = Field(True, description="ground force starts from zero at strike (the foot's "
                               "contact point already lands at zero velocity, eq. 24): no impulsive impact "
                               "spike, which a rigid model without heel pad cannot represent physically")
    stance_spring_nm_per_rad_per_kg: float = Field(5.0, ge=0.0, le=20.0, description="passive (tendon-like) "
                                                   "stiffness of the stance knee and ankle, not in the cost")
    stance_spring_limit_knee_deg: Optional[float] = Field(
        18.0, ge=5.0, le=60.0, description="strain limit of the stance knee's spring, deg: its moment "
        "saturates smoothly, -k d tanh((q - q_rest) / d), so at most k d is carried free (a tendon stretches "
        "only a few per cent; beyond that the muscle, which the cost charges, carries the load); None: "
        "linear (the crouched stance of 2026-12-18). solve() reaches the limited problem through a short "
        "linear-spring path (docs/gait-quality.md: from the cold guess it found a stiff-swing optimum)")
    stance_spring_limit_ankle_deg: Optional[float] = Field(
        15.0, ge=5.0, le=60.0, description="strain limit of the stance ankle's spring, deg (see "
        "stance_spring_limit_knee_deg)")
    stance_knee_rest_deg: Optional[float] = Field(None, ge=0.0, le=60.0, description="rest angle of the "
                                                  "stance knee spring; None: the knee's strike angle "
                                                  "(paper-normal with 15: stance knee 16-57 deg but swing "
                                                  "peak 40 deg and twice the torque cost; see ROBUSTNESS.md)")
    foot_joint_stiffness_nm_per_rad_per_kg: float = Field(
        0.15, ge=0.0, le=5.0, description="passive stiffness of the toe (metatarsophalangeal) and "
        "subtalar joints, not in the cost: the unloaded toes and the light swing foot are otherwise "
        "nearly undetermined")
    accel_regularization: float = Field(1e-4, ge=0.0, le=1.0, description="weight of the joint-"
                                        "acceleration term eps*sum((qdd/100 rad/s^2)^2) added to the "
                                        "torque cost (determines the light distal joints)")
    hessian: Literal["exact", "gauss-newton", "limited-memory"] = Field(
        "exact", description="Ipopt Hessian: exact (AD, node by node: solver.nodal), limited-memory "
        "(L-BFGS) or gauss-newton (the cost's least-squares curvature only)")
    derivatives: Literal["casadi", "nodal"] = Field(
        "nodal", description="first derivatives: assembled node by node (solver.nodal: 10-24x faster "
        "Jacobian) or CasADi's automatic ones of the whole NLP (the same values)")
    objective_scale: float = Field(1000.0, gt=0, le=1e6, description="Ipopt's obj_scaling_factor: the "
                                   "torque cost is O(1e-2) at a running optimum, so unscaled the barrier "
                                   "term dominated it and the exact-Hessian iterates drifted away from "
                                   "active constraints (measured)")
    running_elbow_flexion_deg: tuple[float, float] = Field(
        (70.0, 110.0), description="full55 with arm swing: elbow flexion range held while running. The "
        "torque cost alone folds the arms against the 150 deg goniometric limit (measured on paper-fullbody: "
        "148-150 deg, the lightest arm to swing); runners carry the elbow near a right angle")
    compiled: Literal["never", "cached", "compile"] = Field(
        "cached", description="the larger node functions' derivatives as compiled C (solver.compiled, 4-20x "
        "faster than CasADi's virtual machine): 'cached' uses them when the cache holds them for this model (any subject), "
        "'compile' compiles them first if not (about 1 min on 2 cores for lower26, once), "
        "'never' always uses the virtual machine. Same derivatives either way")
    jit: bool = Field(False, description="deprecated (kept so stored requests stay valid): true is "
                      "compiled='compile'")


class RunningProblem(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    model: Literal["lower26", "full55"] = "lower26"
    height_m: float = Field(1.75, ge=gait.HEIGHT_RANGE_M[0], le=gait.HEIGHT_RANGE_M[1])
    mass_kg: float = Field(75.0, ge=40.0, le=150.0)
    sex: Literal["male", "female"] = "male"
    speed_mps: float = Field(3.0, ge=gait.SPEED_RANGE_MPS[0], le=gait.SPEED_RANGE_MPS[1])
    backpack_kg: float = Field(0.0, ge=0.0, le=40.0)
    level: float = Field(0.0, ge=gait.LEVEL_RANGE[0], le=gait.LEVEL_RANGE[1],
                         description="running expertise, eq. 28 (-0.001 poor .. 0.001 skilled)")
    step_length_m: Optional[float] = Field(None, gt=0, description="override eq. 28")
    flight_time_s: Optional[float] = Field(None, gt=0, description="override eq. 29")
    arm_swing: bool = Field(False, description="full55: the paper's elbow start/end constraints")
    options: SolverOptions = SolverOptions()

    @model_validator(mode="after")
    def _gait_is_physical(self):
        self.timing()  # raises GaitError (a ValueError: pydantic reports it) naming field and range
        return self

    def timing(self) -> gait.GaitTiming:
        return gait.gait_timing(self.speed_mps, self.height_m, self.level, self.step_length_m,
                                self.flight_time_s)

    @classmethod
    def preset(cls, name: str, **overrides) -> "RunningProblem":
        if name not in PRESETS:
            raise KeyError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
        return cls(**{**PRESETS[name], **overrides})

    def to_json(self) -> str:
        return self.model_dump_json()

    @classmethod
    def from_json(cls, text: str) -> "RunningProblem":
        return cls.model_validate(json.loads(text))
