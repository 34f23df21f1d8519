"""Published anthropometric and goniometric tables (data only, no logic beyond scaling).

Segment inertial parameters
    de Leva P. (1996) "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters",
    J. Biomech. 29(9):1223-1230, Table 4 (female and male).  Lengths are the reference subjects'
    longitudinal lengths in metres (female stature 1.735 m, male 1.741 m); mass is a fraction of body
    mass; ``com`` is the centre-of-mass position as a fraction of the length from the *first* named
    endpoint; radii of gyration are fractions of the length about the sagittal (antero-posterior),
    transverse (medio-lateral) and longitudinal axes.

    Endpoints: head VERT-CERV; trunk parts UPT CERV-XYPH, MPT XYPH-OMPH, LPT OMPH-MIDH; upper arm
    SJC-EJC; forearm EJC-WJC; hand WJC-MET3; thigh HJC-KJC; shank KJC-LMAL (ankle); foot HEEL-TTIP.

Foot and body breadths (not in de Leva's table)
    Winter D.A. (2009) "Biomechanics and Motor Control of Human Movement", 4th ed., Fig. 4.1:
    ankle height 0.039 H, foot width 0.055 H, shoulder width 0.259 H, hip width 0.191 H.

Joint ranges of motion
    Norkin C.C., White D.J. (2003) "Measurement of Joint Motion: A Guide to Goniometry", 3rd ed.,
    F.A. Davis, Appendix A (adult normative values, AAOS columns).  Where the runner needs more than
    the non-weight-bearing norm (ankle dorsiflexion in stance), the wider value is stated beside it.
"""
from __future__ import annotations

import math

# name: (length_m, mass_frac, com_frac, r_sag, r_trans, r_long)
DE_LEVA = {
    "male": {
        "stature_m": 1.741, "mass_kg": 73.0,
        "head": (0.2429, 0.0694, 0.5976, 0.362, 0.376, 0.312),
        "upt": (0.1707, 0.1596, 0.2999, 0.716, 0.454, 0.659),
        "mpt": (0.2155, 0.1633, 0.4502, 0.482, 0.383, 0.468),
        "lpt": (0.1457, 0.1117, 0.6115, 0.615, 0.551, 0.587),
        "trunk": (0.6033, 0.4346, 0.4486, 0.372, 0.347, 0.191),
        "upper_arm": (0.2817, 0.0271, 0.5772, 0.285, 0.269, 0.158),
        "forearm": (0.2689, 0.0162, 0.4574, 0.276, 0.265, 0.121),
        "hand": (0.0862, 0.0061, 0.7900, 0.628, 0.513, 0.401),
        "thigh": (0.4222, 0.1416, 0.4095, 0.329, 0.329, 0.149),
        "shank": (0.4340, 0.0433, 0.4459, 0.255, 0.249, 0.103),
        "foot": (0.2581, 0.0137, 0.4415, 0.257, 0.245, 0.124),
    },
    "female": {
        "stature_m": 1.735, "mass_kg": 61.9,
        "head": (0.2437, 0.0668, 0.5894, 0.330, 0.359, 0.318),
        "upt": (0.1425, 0.1545, 0.2077, 0.746, 0.502, 0.718),
        "mpt": (0.2053, 0.1465, 0.4512, 0.433, 0.354, 0.415),
        "lpt": (0.1815, 0.1247, 0.4920, 0.433, 0.402, 0.444),
        "trunk": (0.5293, 0.4257, 0.3782, 0.357, 0.339, 0.171),
        "upper_arm": (0.2751, 0.0255, 0.5754, 0.278, 0.260, 0.148),
        "forearm": (0.2643, 0.0138, 0.4559, 0.261, 0.257, 0.094),
        "hand": (0.0780, 0.0056, 0.7474, 0.531, 0.454, 0.335),
        "thigh": (0.3685, 0.1478, 0.3612, 0.369, 0.364, 0.162),
        "shank": (0.4323, 0.0481, 0.4416, 0.271, 0.267, 0.093),
        "foot": (0.2283, 0.0129, 0.4014, 0.299, 0.279, 0.139),
    },
}

# Winter (2009) fractions of stature.
ANKLE_HEIGHT_FRAC = 0.039
FOOT_WIDTH_FRAC = 0.055
SHOULDER_WIDTH_FRAC = 0.259
HIP_WIDTH_FRAC = 0.191
# Hip joint centres sit about 0.54 of the pelvic (inter-ASIS-like) half width from the midline
# (Bell et al. 1990 regression, 14 % of the inter-ASIS distance medial to the ASIS).
HIP_JOINT_HALF_SPACING_FRAC = 0.5 * HIP_WIDTH_FRAC * 0.54
# Foot layout along HEEL-TTIP: lateral malleolus over ~23 % of the foot length, ball (MTP) at ~73 %.
ANKLE_FROM_HEEL_FRAC = 0.23
MTP_FROM_HEEL_FRAC = 0.73
TOES_MASS_FRAC = 0.15  # share of de Leva's foot mass given to the toe segment (distal to MTP)


def deg(x: float) -> float:
    return math.radians(x)


# Norkin & White (2003), Appendix A (AAOS), in degrees, in runpredict's sign convention
# (flexion/extension/dorsiflexion as in the DOF names).  Per-level spine values split the
# thoracolumbar (flexion 80, extension 25, lateral flexion 35, rotation 45) and cervical
# (flexion 45, extension 45, lateral flexion 45, rotation 60) totals evenly over the joints.
JOINT_LIMITS_DEG = {
    "hip_flexion": (-20.0, 120.0),      # flexion 0-120, extension 0-20
    "hip_adduction": (-45.0, 30.0),     # abduction 0-45, adduction 0-30
    "hip_rotation": (-45.0, 45.0),      # medial 0-45, lateral 0-45
    "knee_angle": (0.0, 140.0),         # flexion 0-135 (AAOS) .. 141; no hyperextension
    "ankle_angle": (-50.0, 30.0),       # plantarflexion 0-50; dorsiflexion 0-20 non-weight-bearing,
                                        # ~30 weight-bearing (needed in running stance)
    "subtalar_angle": (-15.0, 35.0),    # eversion 0-15, inversion 0-35 (ankle-foot complex)
    "mtp_angle": (-45.0, 70.0),         # first MTP flexion 0-45, extension 0-70
    "spine_extension": (-40.0, 12.5),   # per thoracolumbar joint (2 joints)
    "spine_bending": (-17.5, 17.5),
    "spine_rotation": (-22.5, 22.5),
    "neck_extension": (-11.25, 11.25),  # per cervical joint (4 incl. head)
    "neck_bending": (-11.25, 11.25),
    "neck_rotation": (-20.0, 20.0),     # per cervical joint with rotation (3)
    "arm_flex": (-60.0, 180.0),         # shoulder flexion 0-180, extension 0-60
    "arm_add": (-180.0, 20.0),          # abduction 0-180; adduction blocked by the trunk
    "arm_rot": (-90.0, 70.0),           # lateral 0-90, medial 0-70
    "elbow_flex": (0.0, 150.0),
    "pro_sup": (-80.0, 80.0),           # supination 0-80, pronation 0-80
    "wrist_flex": (-70.0, 80.0),        # extension 0-70, flexion 0-80
    "wrist_dev": (-20.0, 30.0),         # radial 0-20, ulnar 0-30
    # Clavicle (not in Norkin & White; Ludewig et al. 2009, J Bone Joint Surg 91: sternoclavicular
    # elevation ~0-45 deg, protraction/retraction ~ +-25 deg).
    "clav_elevation": (-10.0, 45.0),
    "clav_protraction": (-25.0, 25.0),
    # Global orientation is not a joint; these bounds keep the trunk from the ~50 deg forward lean
    # that an unbounded optimum shows (documented modelling choice, not goniometry).
    "pelvis_tilt": (-30.0, 30.0),
    "pelvis_list": (-20.0, 20.0),
    "pelvis_rotation": (-30.0, 30.0),
}
