"""One browser tab: its own scene, controls and plots (viser's per-client ``client.scene`` and
``client.gui``), and its play state.  The server's ticker calls :meth:`Session.tick` ~30 times a second.

Controls (main panel): Play and Pause (two buttons, the one that does nothing now disabled: a click
means what its button says, also when the playback stopped by itself at the end after the page last
showed it playing), one frame back/forward (one sample of the result; it pauses), loop, time
scrubber in seconds and one in % of stride (linked both ways; the % one stays in the current
stride), the stride number and % of stride beside them, speed 0.1x-2x, number of strides,
camera follow, the current phase (support right/left, flight), a job selector, and the job to compare
(a ghost runner, phase-aligned: at the same % of stride, carried forward at the main runner's speed).
Plots (a panel docked on the right): joint angles of the chosen joints, their torques, and the ground
reaction force components in body weights, with a cursor at the current % of stride.  The joints are a
group or one DOF from the dropdown, or any set (up to ten, one colour each) ticked in the folder under
it; viser 1.1 has no multi-select, and the dropdown then reads "(the joints ticked below)".
"""
from __future__ import annotations

import html
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Optional

import numpy as np

from . import plots
from .jobs import JobSource, JobView
from .motion import Motion
from .scene import GHOST, RunnerNodes, add_ground
from .selection import Selection

log = logging.getLogger("runpredict.playback")

PLOT_PERIOD_S = 0.15     # plots refresh at most this often while playing
STATUS_POLL_S = 2.0      # an unfinished job is looked up again this often
NONE = "(none)"


def banner_html(job: Optional[JobView], message: Optional[str] = None) -> str:
    """The coloured state line at the top of the controls."""
    if job is None:
        text, color = message or "no job selected: choose one below", "#555"
    elif job.status == "succeeded":
        text, color = f"Converged ({job.solver_status})", "#1b7f3b"
    elif job.has_result:
        text, color = (f"NOT CONVERGED (status {job.solver_status or '?'}): the solver's last iterate, "
                       f"not a physical gait"), "#b3261e"
    else:
        text, color = job.state_text(), "#8a5a00"
    if message and job is not None:
        text += " - " + message
    return (f'<div class="rp-banner" style="padding:6px 8px;border-radius:4px;color:white;background:{color};'
            f'font-weight:600;font-size:13px">{html.escape(text)}</div>')


def inputs_markdown(job: JobView, result: Optional[dict]) -> str:
    r = job.request
    lines = [f"**Job** `{job.id}`" + (f" (preset {job.preset})" if job.preset else ""),
             f"**Runner**: {r.get('height_m')} m, {r.get('mass_kg')} kg, {r.get('sex')}; model {r.get('model')}",
             f"**Speed** {r.get('speed_mps')} m/s, **backpack** {r.get('backpack_kg') or 0:g} kg"]
    if result:
        g = result.get("gait", {})
        s = result.get("solver", {})
        lines.append(f"**Step** {g.get('step_length_m', 0):.3f} m in {g.get('step_time_s', 0):.3f} s "
                     f"(support {g.get('support_time_s', 0):.3f} s, flight {g.get('flight_time_s', 0):.3f} s, "
                     f"{g.get('cadence_steps_per_min', 0):.0f} steps/min)")
        lines.append(f"**Solver**: {s.get('status')} after {s.get('iterations')} iterations; "
                     f"build {s.get('build_time_s', 0):.1f} s, solve {s.get('solve_time_s', 0):.1f} s")
        for w in s.get("warnings") or []:
            lines.append(f"**Warning**: {w}")
        c = result.get("checks", {})
        if c:
            lines.append(f"**Checks**: vertical impulse ratio {c.get('vertical_impulse_ratio', float('nan')):.3f}, "
                         f"peak vertical GRF {c.get('peak_vertical_grf_bw', float('nan')):.2f} BW")
            k = c.get("knee_deg")
            if k:   # results stored before these checks have neither
                lines.append(f"**Knee**: {k['stance_min']:.0f}-{k['stance_max']:.0f} deg in stance, "
                             f"{k['swing_max']:.0f} deg peak in swing")
            at = c.get("dofs_at_bounds")
            if at:
                lines.append("**On a bound**: " + ", ".join(
                    f"{b['dof']} {b['limit_deg']:+.0f} deg ({100 * b['fraction_of_stride']:.0f} % of the stride)"
                    for b in at))
            out = c.get("max_cop_outside_band_m_samples")
            said = any(w.startswith("CoP outside its band") for w in s.get("warnings") or [])
            if out is not None and out > 1e-3 and not said:   # (a warning of the solver's says it already)
                # the CoP trace drawn here can leave its band between the support nodes (solver.solve._checks)
                band = (result.get("request", {}).get("options") or {}).get("cop_band_m", 0.02)
                lines.append(f"**CoP**: up to {100 * out:.1f} cm outside its +-{100 * band:.0f} cm band around the "
                             f"rolling contact line at the samples shown (the contact rules hold at the support "
                             f"nodes; n_support_nodes null imposes them at every sample)")
    if job.solve_seconds is not None:
        lines.append(f"**Job time** {job.solve_seconds:.1f} s")
    return "  \n".join(lines)


def _log_failure(fut) -> None:
    if not fut.cancelled() and fut.exception() is not None:
        log.error("playback click", exc_info=fut.exception())


class Session:
    def __init__(self, client, source: JobSource, selection: Selection, api_base: str):
        self.client, self.source, self.sel, self.api_base = client, source, selection, api_base
        self.owner = selection.owner if selection.owner is not None else ""
        self.lock = threading.RLock()
        self.closed = False
        self.job: Optional[JobView] = None
        self.motion: Optional[Motion] = None
        self.ghost_motion: Optional[Motion] = None
        self.runner: Optional[RunnerNodes] = None
        self.ghost: Optional[RunnerNodes] = None
        self.t = 0.0
        self.playing = False
        self.last_tick = time.monotonic()
        self.last_plot = 0.0
        self.last_poll = time.monotonic()
        self.choices: dict[str, str] = {}
        self.dofs: list[str] = []            # the joints of the angle and torque plots
        self.joint_boxes: dict = {}          # DOF name -> its checkbox (for the loaded model)
        self.joint_folder = None
        # play, pause and frame steps run here, one at a time, in the order the clicks arrived (viser runs
        # plain callbacks in a pool of 32 threads: two quick clicks could apply in either order)
        self._clicks = ThreadPoolExecutor(max_workers=1, thread_name_prefix="playback-clicks")
        self._build_gui()
        if selection.error and not selection.job:
            self.banner.content = banner_html(None, selection.error)
        if selection.job:
            self.load(selection.job, compare=selection.compare, plots_choice=plots.FIG14 if selection.plots == "spine"
                      else None, message=selection.error)
            if selection.error:  # e.g. an expired ticket: say so, show nothing
                self._clear_scene()

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.client.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        self.banner = gui.add_html(banner_html(None))
        self.title = gui.add_markdown("")
        with gui.add_folder("Playback"):
            self.play = gui.add_button("Play")
            self.pause = gui.add_button("Pause", disabled=True)
            self.frames = gui.add_button_group("Step one frame", ("◀ frame", "frame ▶"))
            self.time = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.001, initial_value=0.0)
            self.pct = gui.add_slider("Stride (%)", min=0.0, max=100.0, step=0.1, initial_value=0.0)
            self.where = gui.add_text("Stride", initial_value="-", disabled=True)
            self.phase = gui.add_text("Phase", initial_value="-", disabled=True)
            self.speed = gui.add_slider("Speed (x)", min=0.1, max=2.0, step=0.1, initial_value=1.0)
            self.loop = gui.add_checkbox("Loop", initial_value=True)
            self.n_strides = gui.add_slider("Strides", min=1, max=10, step=1, initial_value=3)
            self.follow = gui.add_checkbox("Camera follows", initial_value=True)
        with gui.add_folder("Job and comparison"):
            self.job_dd = gui.add_dropdown("Job", (NONE,), initial_value=NONE)
            self.cmp_dd = gui.add_dropdown("Compare (ghost)", (NONE,), initial_value=NONE)
            self.fig14 = gui.add_button("Figure 14: spine angles, normal vs backpack")
            self.links = gui.add_markdown("")
        with gui.add_folder("Inputs and solver"):
            self.inputs = gui.add_markdown("")
        self.panel = gui.add_panel()
        self.plot_tab = self.panel.add_tab("Plots")
        with self.plot_tab:
            self.joint_dd = gui.add_dropdown("Joint angles", (plots.FIG14,), initial_value=plots.FIG14, order=0)
            self.joint_folder = gui.add_folder("Choose joints (tick several)", expand_by_default=False, order=0.5)
        self.p_handles = {}
        self.panel.dock_right()
        self.panel.set_width(460)

        # The callbacks are coroutines: viser awaits them on its event loop right after it stored the
        # click, so the step group's value read here is this click's button (a plain callback runs later
        # in a thread, and reads whatever the group's last click set).  Play and Pause each do only what
        # they say (a Pause that arrives after the playback stopped at the end leaves it stopped).
        async def play(e):
            self._in_order(self._set_playing, True)

        async def pause(e):
            self._in_order(self._set_playing, False)

        async def step(e):
            self._in_order(self._step, -1 if e.target.value.startswith("◀") else 1)

        self.play.on_click(play)
        self.pause.on_click(pause)
        self.frames.on_click(step)
        self.time.on_update(self._user_time)
        self.pct.on_update(self._user_percent)
        self.n_strides.on_update(lambda e: e.client is not None and self._set_strides(int(self.n_strides.value)))
        self.job_dd.on_update(lambda e: e.client is not None and self._pick_job())
        self.cmp_dd.on_update(lambda e: e.client is not None and self._pick_compare())
        self.joint_dd.on_update(lambda e: e.client is not None and self._choose(self.joint_dd.value))
        self.follow.on_update(lambda e: e.client is not None and self._refollow())
        self.fig14.on_click(lambda e: self.figure14())

    def _refresh_lists(self) -> None:
        jobs = self.source.with_results(self.owner)
        self.choices = {j.label(): j.id for j in jobs}
        labels = tuple(self.choices)
        cur = self.job.label() if self.job else NONE
        opts = labels if cur in labels else ((cur,) + labels if self.job else (NONE,) + labels)
        self.job_dd.options = opts or (NONE,)
        self.job_dd.value = cur if cur in opts else opts[0]
        cmp_opts = (NONE,) + tuple(lbl for lbl in labels if not self.job or self.choices[lbl] != self.job.id)
        self.cmp_dd.options = cmp_opts
        self.cmp_dd.value = self._ghost_label() if self._ghost_label() in cmp_opts else NONE

    def _ghost_label(self) -> str:
        gid = getattr(self, "ghost_id", None)
        return next((lbl for lbl, i in self.choices.items() if i == gid), NONE)

    # ------------------------------------------------------------------ loading
    def load(self, job_id: str, compare: Optional[str] = None, plots_choice: Optional[str] = None,
             message: Optional[str] = None) -> None:
        with self.lock:
            job = self.source.job(job_id, self.owner)
            self._clear_scene()
            self.job, self.motion, self.ghost_motion, self.ghost_id = job, None, None, None
            if job is None:
                self.banner.content = banner_html(None, message or f"no job {job_id!r}")
                self.title.content = ""
                self._refresh_lists()
                return
            result = self.source.result(job)
            self.banner.content = banner_html(job, message)
            self.title.content = f"### {html.escape(job.label())}\n{html.escape(job.state_text())}"
            self.inputs.content = inputs_markdown(job, result)
            self.links.content = (f"[offline copy]({self.api_base}/v1/jobs/{job.id}/playback.html) · "
                                  f"[result JSON]({self.api_base}/v1/jobs/{job.id}/result) · exports: " + " · ".join(
                                      f"[{f}]({self.api_base}/v1/jobs/{job.id}/export/{f})"
                                      for f in ("csv", "opensim", "bvh", "urdf")) if job.has_result else "")
            if result is not None:
                try:
                    self.motion = Motion(result, n_strides=int(self.n_strides.value))
                except Exception as e:  # a result the playback cannot read: say so, do not crash the tab
                    log.exception("playback of job %s", job.id)
                    self.banner.content = banner_html(job, f"this result cannot be played: {e}")
            self._refresh_lists()
            if self.motion is None:
                return
            m = self.motion
            self.world = add_ground(self.client.scene, m)
            self.runner = RunnerNodes(self.client.scene, m)
            self.joint_dd.options = tuple(plots.joint_choices(m))
            self._joint_boxes(m)
            keep = [d for d in self.dofs if d in self.joint_boxes]   # the same joints, if this model has them
            self._set_dofs(plots.selected_dofs(plots_choice, m) if plots_choice in self.joint_dd.options
                           else keep or plots.selected_dofs(self.joint_dd.options[0], m), replot=False)
            self.time.max = round(m.duration, 3)
            self.time.step = 0.001
            self.t = 0.0
            self.set_compare(compare)
            self._render(force_plots=True)

    def _clear_scene(self) -> None:
        for r in (self.runner, self.ghost):
            if r is not None:
                r.remove()
        self.runner = self.ghost = None

    def set_compare(self, job_id: Optional[str]) -> None:
        with self.lock:
            if self.ghost is not None:
                self.ghost.remove()
            self.ghost, self.ghost_motion, self.ghost_id = None, None, None
            if job_id and self.motion is not None:
                job = self.source.job(job_id, self.owner)
                result = self.source.result(job) if job else None
                if result is None:
                    self.client.add_notification("Compare", f"job {job_id} has no result to compare with",
                                                 color="red", auto_close_seconds=6.0)
                else:
                    self.ghost_id = job.id
                    self.ghost_motion = Motion(result, n_strides=1)
                    self.ghost = RunnerNodes(self.client.scene, self.ghost_motion, prefix=GHOST, ghost=True)
            self._refresh_lists()
            self._render(force_plots=True)

    def figure14(self) -> None:
        """Compare with the newest job on the other side of the backpack question, spine angles shown."""
        if self.job is None or self.motion is None:
            return
        loaded = (self.job.request.get("backpack_kg") or 0) > 0
        other = next((j for j in self.source.with_results(self.owner)
                      if j.id != self.job.id and ((j.request.get("backpack_kg") or 0) > 0) != loaded), None)
        if other is None:
            self.client.add_notification(
                "Figure 14", "no job " + ("without" if loaded else "with") + " a backpack to compare with: submit "
                + ("paper-normal" if loaded else "paper-backpack") + " first", color="yellow", auto_close_seconds=8.0)
            return
        self._set_dofs(plots.selected_dofs(plots.FIG14, self.motion), replot=False)
        self.set_compare(other.id)

    # ------------------------------------------------------------------ joints of the plots
    def _joint_boxes(self, m: Motion) -> None:
        """One checkbox per rotational DOF of the loaded model (rebuilt when a job of another model is
        loaded)."""
        names = plots.rotational_dofs(m)
        if list(self.joint_boxes) == names:
            return
        gui = self.client.gui
        for box in self.joint_boxes.values():
            box.remove()
        with self.joint_folder:
            self.joint_boxes = {d: gui.add_checkbox(d, d in self.dofs) for d in names}
        for d, box in self.joint_boxes.items():
            box.on_update(lambda e, d=d: e.client is not None and self._tick_joint(d, bool(e.target.value)))

    def _set_dofs(self, dofs, replot: bool = True) -> None:
        """Plot these joints; the checkboxes and the dropdown say so."""
        with self.lock:
            self.dofs = list(dict.fromkeys(dofs))
            for d, box in self.joint_boxes.items():
                box.value = d in self.dofs
            if self.motion is not None:
                self.joint_dd.value = plots.choice_for(self.dofs, self.motion)
            if replot:
                self._plots()

    def _choose(self, choice: str) -> None:
        """A dropdown entry picked in the browser: its joints (the custom entry keeps the ticked ones)."""
        if self.motion is not None and choice != plots.CUSTOM:
            self._set_dofs(plots.selected_dofs(choice, self.motion))

    def _tick_joint(self, dof: str, on: bool) -> None:
        with self.lock:
            if on and dof not in self.dofs and len(self.dofs) >= plots.MAX_JOINTS:
                self.joint_boxes[dof].value = False
                self.client.add_notification("Joints", f"at most {plots.MAX_JOINTS} joints at a time: untick one "
                                             "first", color="yellow", auto_close_seconds=6.0)
                return
            self._set_dofs(self.dofs + [dof] if on else [d for d in self.dofs if d != dof])

    def _pick_job(self) -> None:
        jid = self.choices.get(self.job_dd.value)
        if jid and (self.job is None or jid != self.job.id):
            self.load(jid)

    def _pick_compare(self) -> None:
        self.set_compare(self.choices.get(self.cmp_dd.value))

    # ------------------------------------------------------------------ play state
    def _in_order(self, fn, *args) -> None:
        """Run ``fn(*args)`` after the clicks before it (on the session's one click thread)."""
        if self.closed:
            return
        try:
            fut = self._clicks.submit(fn, *args)
        except RuntimeError:  # closed meanwhile
            return
        fut.add_done_callback(_log_failure)

    def _set_playing(self, on: bool) -> None:
        """Play or pause (idempotent: playing already, Play changes nothing; paused already, Pause);
        Play at the end starts over."""
        with self.lock:
            if self.motion is None or on == self.playing:
                return
            if on and self.t >= self.motion.duration - 1e-9:
                self.t = 0.0
            self.playing = on
            self.play.disabled = on
            self.pause.disabled = not on
            self.last_tick = time.monotonic()

    def _step(self, n: int) -> None:
        with self.lock:
            if self.motion is None:
                return
            self._set_playing(False)
            dt = float(self.motion.t[1] - self.motion.t[0])
            self.t = float(np.clip(round(self.t / dt) * dt + n * dt, 0.0, self.motion.duration))
            self._render(force_plots=True)

    def _user_time(self, event) -> None:
        if event.client is None:  # our own update from the ticker
            return
        with self.lock:
            self.t = float(self.time.value)
            self._render(force_plots=True)

    def _user_percent(self, event) -> None:
        """The % of stride slider: the same stride, that far into it."""
        if event.client is None:
            return
        with self.lock:
            m = self.motion
            if m is None:
                return
            k = m.locate(self.t)[0]
            self.t = float(min(k * m.T + float(self.pct.value) / 100.0 * m.T, m.duration))
            self._render(force_plots=True)

    def _set_strides(self, n: int) -> None:
        with self.lock:
            if self.motion is None:
                return
            frac = self.t / self.motion.duration if self.motion.duration else 0.0
            self.motion.n_strides = n
            self.time.max = round(self.motion.duration, 3)
            self.t = frac * self.motion.duration
            self.runner.add_decorations()
            self._render(force_plots=False)

    def tick(self) -> None:
        """Advance the clock while playing; look an unfinished job up again now and then."""
        now = time.monotonic()
        with self.lock:
            if self.closed:
                return
            if self.motion is None:
                if self.job is not None and not self.job.has_result and now - self.last_poll > STATUS_POLL_S \
                        and self.job.status not in ("cancelled",) and not self.sel.error:
                    self.last_poll = now
                    fresh = self.source.job(self.job.id, self.owner)
                    if fresh is not None and (fresh.status != self.job.status or fresh.has_result):
                        self.load(self.job.id)
                return
            dt = now - self.last_tick
            self.last_tick = now
            if not self.playing:
                return
            self.t += dt * float(self.speed.value)
            d = self.motion.duration
            if self.t >= d:
                if self.loop.value:
                    self.t %= d
                else:
                    self.t = d
                    self._set_playing(False)
            self._render(force_plots=False)

    # ------------------------------------------------------------------ drawing
    def _render(self, force_plots: bool) -> None:
        m = self.motion
        if m is None or self.runner is None:
            return
        t = self.t
        k, tau, _, _ = m.locate(t)
        with self.client.atomic():
            self.runner.set_time(t)
            if self.ghost is not None:
                g = self.ghost_motion
                frac = tau / m.T if m.T else 0.0
                self.ghost.set_time(frac * g.T, dx=k * m.D + frac * (m.D - g.D))
            self.time.value = round(t, 3)
            self.pct.value = round(m.percent(t), 1)
            self.where.value = f"stride {k + 1}/{m.n_strides} · {m.percent(t):5.1f} % · {tau:.3f} s of {m.T:.3f} s"
            self.phase.value = m.phase(t)
            self._follow(m.q_at(t)[m.ix] if self.follow.value else m.st.q[0, m.ix])
        now = time.monotonic()
        if force_plots or now - self.last_plot > PLOT_PERIOD_S:
            self.last_plot = now
            self._plots()

    def _refollow(self) -> None:
        """Toggling "Camera follows" redraws now, not at the next change of time (paused, that may be never)."""
        with self.lock:
            self._render(force_plots=False)

    def _follow(self, x: float) -> None:
        """Keep the runner in view: move the world back by the distance run (the camera stays)."""
        self.world.position = (-(x - self.motion.st.q[0, self.motion.ix]), 0.0, 0.0)

    def _plots(self, force: bool = False) -> None:
        """Update the curves; a plot whose series change is replaced whole (a series update and a data
        update arriving apart would briefly disagree in length in the browser)."""
        m = self.motion
        if m is None:
            return
        pct = m.percent(self.t)
        for order, kind in enumerate(("angles", "torques", "grf"), start=1):
            data, series, title = plots.curves(kind, m, self.dofs, pct, self.ghost_motion)
            h = self.p_handles.get(kind)
            if h is not None and h.series == series and h.title == title:
                h.data = data
                continue
            if h is not None:
                h.remove()
            with self.plot_tab:
                self.p_handles[kind] = self.client.gui.add_uplot(
                    data, series, title=title, height=230, scales=plots.SCALES, axes=plots.AXES,
                    legend=plots.LEGEND, order=order)

    def close(self) -> None:
        with self.lock:
            self.closed = True
        self._clicks.shutdown(wait=False, cancel_futures=True)
