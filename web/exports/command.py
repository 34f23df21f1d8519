"""``runpredict export {csv,opensim,bvh,urdf} RESULT.json --out PATH``: the command-line wrapper.

Exit codes: 0 written, 2 the result file is missing or not an exportable result (the message names
the file or the field).
"""
from __future__ import annotations

import os
import sys

EXIT_OK, EXIT_INVALID = 0, 2


def add_export_command(subparsers) -> None:
    from . import FORMATS
    from .bvh import DEFAULT_FPS

    e = subparsers.add_parser("export", help="write a result as CSV, an OpenSim zip, BVH or URDF")
    e.add_argument("format", choices=sorted(FORMATS), help="; ".join(f"{f.name}: {f.description}"
                                                               for f in FORMATS.values()))
    e.add_argument("result", help="a result JSON written by 'runpredict solve'")
    e.add_argument("--out", "-o", help="output file (default: the result's name with the format's suffix)")
    e.add_argument("--fps", type=float, default=DEFAULT_FPS, help="bvh: frames per second (default %(default)s)")
    e.add_argument("--unit", choices=["cm", "m"], default="cm", help="bvh: length unit (default %(default)s)")
    e.set_defaults(func=run_export)


def run_export(a) -> int:
    from . import FORMATS, ExportError, export, load_result

    fmt = FORMATS[a.format]
    out = a.out or os.path.splitext(a.result)[0] + fmt.suffix
    try:
        result = load_result(a.result)
        data = export(result, a.format, **({"fps": a.fps, "unit": a.unit} if a.format == "bvh" else {}))
    except ExportError as e:
        print(f"runpredict export: {e}", file=sys.stderr)
        return EXIT_INVALID
    with open(out, "wb") as f:
        f.write(data)
    print(out)
    return EXIT_OK
