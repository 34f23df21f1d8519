"""URDF export: the solver's own URDF from the result (``model.urdf``), unchanged.

Every DOF is one URDF joint named after it (the six global DOF included: the root is three prismatic
and three revolute joints from ``world``, not a floating joint), massless links between the joints of
a multi-DOF group, and each link's inertial block the exact merged rigid body.  The world is y-up:
give tools that assume z-up gravity ``(0, -9.81, 0)`` (see :mod:`solver.urdf`).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from ._result import ExportError, check_result

__all__ = ["to_urdf"]


def to_urdf(result: dict) -> str:
    check_result(result)
    text = result["model"]["urdf"]
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise ExportError(f"result 'model.urdf' is not valid XML: {e}") from None
    if root.tag != "robot":
        raise ExportError(f"result 'model.urdf' has root <{root.tag}>, expected <robot>")
    return text
