"""The offline copy of a job's playback: one self-contained HTML file that plays with no server.

The scene of :mod:`web.playback.scene` is recorded frame by frame with viser's scene serializer
(``get_scene_serializer()``, ``insert_sleep(1 / fps)`` between frames) on a private, short-lived
ViserServer (loopback, a free port, no clients: recording on the live server would show the frames to
its clients), and ``as_html()`` turns the recording into viser's page with the data embedded; that page
has its own play/pause, time scrubber and speed selector.  GUI elements are not part of viser
recordings, so the state banner and the job's inputs are added to the page as plain HTML, and the
curves as SVG plots (spine angles, right leg, vertical GRF in body weights) whose time cursor a small
script moves to the player's clock; the phase and the place in the stride are a scene label above the
runner, updated in every recorded frame.
"""
from __future__ import annotations

import contextlib
import html
import io
import threading

import numpy as np

from . import plots
from .jobs import JobView
from .motion import Motion
from .scene import RunnerNodes, add_ground
from .server import INITIAL_CAMERA, quiet_viser_server
from .session import banner_html

_lock = threading.Lock()   # one recording at a time (each one is brief)


def record_html(result: dict, job: JobView, n_strides: int = 3, fps: float = 30.0) -> str:
    motion = Motion(result, n_strides=n_strides)
    with _lock:
        server = quiet_viser_server("127.0.0.1", 0)
        try:
            cam = server.initial_camera
            cam.up, cam.position, cam.look_at = (INITIAL_CAMERA["up"], INITIAL_CAMERA["position"],
                                                 INITIAL_CAMERA["look_at"])
            ser = server.get_scene_serializer()
            world = add_ground(server.scene, motion)
            runner = RunnerNodes(server.scene, motion)
            n = max(2, int(round(motion.duration * fps)) + 1)
            x0 = motion.st.q[0, motion.ix]
            # where the live page has its phase and stride boxes: a label above the runner, recorded with
            # the frames (the camera follows, so the runner stays at x0 in the recording's frame)
            label = server.scene.add_label("/runpredict_phase", where_text(motion, 0.0),
                                           position=(float(x0), float(np.max(motion.com[:, 1])) + 0.95, 0.0),
                                           anchor="bottom-center")
            for t in np.linspace(0.0, motion.duration, n):
                runner.set_time(float(t))
                label.text = where_text(motion, float(t))
                world.position = (-(motion.q_at(float(t))[motion.ix] - x0), 0.0, 0.0)  # the camera follows
                ser.insert_sleep(1.0 / fps)
            page = ser.as_html()
        finally:
            with contextlib.redirect_stdout(io.StringIO()):
                server.stop()
    return _decorate(page, motion, job, result)


def where_text(motion: Motion, t: float) -> str:
    """The phase and the place in the stride at time ``t``, as the live page's boxes show them."""
    k, _, _, _ = motion.locate(t)
    return f"{motion.phase(t)} · stride {k + 1}/{motion.n_strides} · {motion.percent(t):.0f} % of stride"


def _svg_plot(title: str, x_series: list, width: int = 300, height: int = 150) -> str:
    """A small static line plot: ``x_series`` is [(label, color, x (0-100), y)]."""
    ys = np.concatenate([s[3] for s in x_series]) if x_series else np.zeros(1)
    lo, hi = float(np.nanmin(ys)), float(np.nanmax(ys))
    if hi - lo < 1e-9:
        lo, hi = lo - 1, hi + 1
    L, R, T, B = 34, 6, 16, 16

    def px(x, y):
        return L + x / 100 * (width - L - R), T + (hi - y) / (hi - lo) * (height - T - B)

    out = [f'<svg width="{width}" height="{height}" style="background:white" class="rp-plot" '
           f'data-x0="{L}" data-x100="{width - R}">',
           f'<text x="{L}" y="11" font-size="11">{html.escape(title)}</text>',
           f'<text x="2" y="{T + 8}" font-size="9">{hi:.3g}</text>',
           f'<text x="2" y="{height - B}" font-size="9">{lo:.3g}</text>',
           f'<text x="{width - 60}" y="{height - 3}" font-size="9">% stride</text>',
           f'<rect x="{L}" y="{T}" width="{width - L - R}" height="{height - T - B}" fill="none" stroke="#ccc"/>']
    for label, color, x, y in x_series:
        pts = " ".join("%.1f,%.1f" % px(a, b) for a, b in zip(x, y) if np.isfinite(b))
        out.append(f'<polyline fill="none" stroke="{color}" stroke-width="1.3" points="{pts}">'
                   f'<title>{html.escape(label)}</title></polyline>')
    # the time cursor, moved by the page's script (_CURSOR_JS) to the recording's clock
    out.append(f'<line class="rp-cursor" x1="{L}" x2="{L}" y1="{T}" y2="{height - B}" stroke="#222" '
               'stroke-width="1" stroke-dasharray="3,2"/>')
    out.append("</svg>")
    return "".join(out)


# Moves the plots' cursors to viser's playback clock, as % of the stride, whenever the clock changes.  The
# clock: the player's hidden input (full precision; the number box beside it shows it rounded to 0.1 s); a
# hidden input's value is its content attribute, so a MutationObserver sees every change (timers and
# animation frames were starved for up to a second while the page rendered in software, and the cursor
# trailed the clock).
_CURSOR_JS = """<script>(function () {
  var T = %r, D = %r;
  function clock() {
    var inputs = document.querySelectorAll("input[type=hidden]");
    for (var i = 0; i < inputs.length; i++) {
      var v = parseFloat(inputs[i].value);
      if (isFinite(v)) return v;
    }
    return null;
  }
  function update() {
    var t = clock();
    if (t === null) return;
    t = Math.min(Math.max(t, 0), D);
    var pct = t >= D ? 100 : 100 * (t %% T) / T;
    var plots = document.querySelectorAll("svg.rp-plot");
    for (var i = 0; i < plots.length; i++) {
      var a = parseFloat(plots[i].dataset.x0), b = parseFloat(plots[i].dataset.x100);
      var x = (a + pct / 100 * (b - a)).toFixed(1);
      var c = plots[i].querySelector("line.rp-cursor");
      c.setAttribute("x1", x); c.setAttribute("x2", x); c.dataset.percent = pct.toFixed(2);
    }
  }
  new MutationObserver(update).observe(document.body, {subtree: true, childList: true, attributes: true,
                                                       attributeFilter: ["value"]});
  update();
})();</script>"""


def _decorate(page: str, motion: Motion, job: JobView, result: dict) -> str:
    x = 100.0 * motion.t / motion.T
    names = motion.st.dof_names
    spine = [d for d in plots.SPINE if d in names]
    leg = [d for d in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r") if d in names]
    figs = [
        _svg_plot("Spine angles (deg)", [(d, plots.PALETTE[k], x, np.degrees(motion.st.q[:, names.index(d)]))
                                         for k, d in enumerate(spine)]),
        _svg_plot("Right leg angles (deg)", [(d, plots.PALETTE[k], x, np.degrees(motion.st.q[:, names.index(d)]))
                                             for k, d in enumerate(leg)]),
        _svg_plot("Vertical GRF (BW)", [(s, c, x, motion.st.grf_n[s][:, 1] / motion.bw_n)
                                        for s, c in (("right", "#d62728"), ("left", "#1f77b4"))]),
    ]
    r = job.request
    info = (f"{html.escape(job.label())}<br>{r.get('height_m')} m, {r.get('mass_kg')} kg, {r.get('sex')}, "
            f"{r.get('speed_mps')} m/s, backpack {r.get('backpack_kg') or 0:g} kg, model {r.get('model')}; "
            f"{motion.n_strides} strides of {motion.T:.3f} s")
    overlay = (
        '<div id="runpredict-offline" style="position:fixed;left:12px;bottom:64px;z-index:1000;max-width:330px;'
        'font-family:sans-serif;font-size:12px;background:rgba(255,255,255,0.92);padding:8px;border-radius:6px;'
        'box-shadow:0 1px 4px rgba(0,0,0,0.3)">'
        f'{banner_html(job)}<div style="margin:6px 0">{info}</div>'
        '<details><summary>plots</summary>' + "<br>".join(figs) + '</details>'
        '<div style="color:#666;margin-top:4px">offline copy from runpredict; controls at the bottom</div></div>'
        + _CURSOR_JS % (float(motion.T), float(motion.duration)))
    body_end = page.rindex("</body>")
    return page[:body_end] + overlay + page[body_end:]
