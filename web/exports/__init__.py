"""Exports of a result to formats that other tools read.

Each format is a pure function ``render(result: dict, **options) -> bytes`` of the result JSON (no
solver, no server): an HTTP endpoint or the ``runpredict export`` subcommand is a thin wrapper around
:func:`export` (only ``bvh`` takes options: ``fps``, ``unit``).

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
    render: Callable[..., bytes]      # render(result, **options)
    description: str
    options: tuple = ()               # names of the keyword options render takes


def _csv(result):
    from .csv import to_csv
    return to_csv(result).encode()


def _opensim(result):
    from .opensim import to_opensim_zip
    return to_opensim_zip(result)


def _bvh(result, fps=None, unit="cm"):
    from .bvh import DEFAULT_FPS, to_bvh
    return to_bvh(result, fps=DEFAULT_FPS if fps is None else fps, unit=unit).encode()


def _urdf(result):
    from .urdf import to_urdf
    return to_urdf(result).encode()


FORMATS = {
    "csv": Format("csv", "text/csv", ".csv", _csv, "one wide table of the stride (SI units, degrees)"),
    "opensim": Format("opensim", "application/zip", ".zip", _opensim,
                      "OpenSim model (.osim), kinematics and ground reaction .mot, ExternalLoads .xml"),
    "bvh": Format("bvh", "application/octet-stream", ".bvh", _bvh, "BioVision hierarchy and motion",
                  ("fps", "unit")),
    "urdf": Format("urdf", "application/xml", ".urdf", _urdf, "the solver's URDF (y-up world)"),
}


def export(result: dict, fmt: str, **options) -> bytes:
    """Render ``result`` in format ``fmt`` (a key of :data:`FORMATS`); raises :class:`ExportError`."""
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; choose one of {sorted(FORMATS)}")
    unknown = sorted(set(options) - set(FORMATS[fmt].options))
    if unknown:
        raise ExportError(f"format {fmt!r} takes no option {', '.join(unknown)} "
                          f"(it takes: {', '.join(FORMATS[fmt].options) or 'none'})")
    check_result(result)
    return FORMATS[fmt].render(result, **options)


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
