"""``runpredict export {csv,opensim,bvh,urdf} (RESULT.json | --job ID) --out PATH``: the command-line wrapper.

With ``--job``, the file comes from a running service's ``/v1/jobs/{id}/export/{format}`` (``--url``,
``--token`` or ``RUNPREDICT_URL``, ``RUNPREDICT_TOKEN``), exported there from the stored result.

Exit codes: 0 written, 2 the result file is missing or not an exportable result (the message names
the file or the field), or the service refused the request (the message is its problem title and
detail: an unknown job, a job without a result yet); 1 the service could not be reached.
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
    e.add_argument("result", nargs="?", help="a result JSON written by 'runpredict solve' (or give --job)")
    e.add_argument("--job", help="instead of a file: the job ID on a running service (--url, --token)")
    e.add_argument("--url", default=os.environ.get("RUNPREDICT_URL", "http://127.0.0.1:8000"),
                   help="with --job: the service base URL (env RUNPREDICT_URL)")
    e.add_argument("--token", default=os.environ.get("RUNPREDICT_TOKEN"), help="with --job: bearer token "
                   "(env RUNPREDICT_TOKEN)")
    e.add_argument("--out", "-o", help="output file (default: the result's name, or runpredict-JOB, with the "
                   "format's suffix)")
    e.add_argument("--fps", type=float, default=DEFAULT_FPS, help="bvh: frames per second (default %(default)s)")
    e.add_argument("--unit", choices=["cm", "m"], default="cm", help="bvh: length unit (default %(default)s)")
    e.set_defaults(func=run_export)


def run_export(a) -> int:
    from . import FORMATS, ExportError, export, load_result

    fmt = FORMATS[a.format]
    if (a.result is None) == (a.job is None):
        print("runpredict export: give a result file or --job ID (one of them)", file=sys.stderr)
        return EXIT_INVALID
    if a.job is not None:
        return _export_job(a, fmt)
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


def _export_job(a, fmt) -> int:
    import httpx

    out = a.out or f"runpredict-{a.job[:8]}{fmt.suffix}"
    params = {"fps": a.fps, "unit": a.unit} if fmt.name == "bvh" else {}
    headers = {"Authorization": f"Bearer {a.token}"} if a.token else {}
    try:
        r = httpx.get(f"{a.url.rstrip('/')}/v1/jobs/{a.job}/export/{fmt.name}", params=params, headers=headers,
                      timeout=httpx.Timeout(30.0, read=120.0))
    except httpx.HTTPError as e:
        print(f"runpredict export: cannot reach the service at {a.url}: {e}", file=sys.stderr)
        return 1
    if r.status_code != 200:
        try:
            p = r.json()
            msg = f"{p.get('title')}: {p.get('detail', '')}"
        except ValueError:
            msg = r.text[:200]
        print(f"runpredict export: error {r.status_code}: {msg}", file=sys.stderr)
        return EXIT_INVALID
    with open(out, "wb") as f:
        f.write(r.content)
    print(out)
    return EXIT_OK
