"""Exports of a result to formats that other tools read.

Each format is a pure function ``render(result: dict) -> bytes`` of the result JSON (no solver, no
server): an HTTP endpoint or the ``runpredict export`` subcommand is a thin wrapper around
:func:`export`.

=========  ==========================================  ==============================================
format     what                                        module
=========  ==========================================  ==============================================
csv        one wide table of the stride, units in      :mod:`web.exports.csv`
           the header
opensim    zip: ``.osim`` model, kinematics ``.mot``,  :mod:`web.exports.opensim`
           ground reaction ``.mot`` + ``ExternalLoads``
bvh        BioVision hierarchy + motion (animation)    :mod:`web.exports.bvh`
urdf       the solver's URDF (robotics tools)          :mod:`web.exports.urdf`
=========  ==========================================  ==============================================

Errors: every problem with the input is an :class:`ExportError` (a ``ValueError``) whose message
names the missing or malformed field.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Callable

from ._result import ExportError, check_result

__all__ = ["ExportError", "Format", "FORMATS", "export", "load_result", "check_result"]


@dataclass(frozen=True)
class Format:
    name: str
    media_type: str
    suffix: str                       # file name ending, with the dot
    render: Callable[[dict], bytes]
    description: str


def _csv(result):
    from .csv import to_csv
    return to_csv(result).encode()


def _opensim(result):
    from .opensim import to_opensim_zip
    return to_opensim_zip(result)


def _bvh(result):
    from .bvh import to_bvh
    return to_bvh(result).encode()


def _urdf(result):
    from .urdf import to_urdf
    return to_urdf(result).encode()


FORMATS = {
    "csv": Format("csv", "text/csv", ".csv", _csv, "one wide table of the stride (SI units, degrees)"),
    "opensim": Format("opensim", "application/zip", ".zip", _opensim,
                      "OpenSim model (.osim), kinematics and ground reaction .mot, ExternalLoads .xml"),
    "bvh": Format("bvh", "application/octet-stream", ".bvh", _bvh, "BioVision hierarchy and motion"),
    "urdf": Format("urdf", "application/xml", ".urdf", _urdf, "the solver's URDF (y-up world)"),
}


def export(result: dict, fmt: str) -> bytes:
    """Render ``result`` in format ``fmt`` (a key of :data:`FORMATS`); raises :class:`ExportError`."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; choose one of {sorted(FORMATS)}")
    check_result(result)
    return FORMATS[fmt].render(result)


def load_result(path) -> dict:
    """Read a result JSON file; :class:`ExportError` names what is wrong with it."""
    try:
        with open(path, encoding="utf-8") as f:
            result = json.load(f)
    except FileNotFoundError:
        raise ExportError(f"result file not found: {path}") from None
    except IsADirectoryError:
        raise ExportError(f"result file is a directory: {path}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ExportError(f"result file is not valid JSON: {path}: {e}") from None
    check_result(result)
    return result
