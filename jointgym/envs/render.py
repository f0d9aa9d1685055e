"""``render_mode="rgb_array"`` pictures: the deflected beams (each labelled and in its own colour),
the chain of spans or the SDOF mass, each joint coloured by stick/slip (and an active one sized by
its normal force), a normal-force gauge (on several joints the largest force), and the time,
forces and energy in words. Drawn with matplotlib's Agg canvas; one figure is
kept and updated per renderer.

Playback (``playback``): one frame per control period ``dt``, played at
``render_fps = min(1 / dt, MAX_RENDER_FPS)``, so a recorded video (Gymnasium's ``RecordVideo``
reads ``metadata["render_fps"]``) runs ``render_slow_motion = 1 / (dt render_fps)`` times slower
than real time: 20 at the default ``dt = 1 ms`` (50 fps), real time for ``dt >= 20 ms``. Every
frame states the factor.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.envs.batched import JointBatch

WIDTH, HEIGHT, DPI = 640, 320, 80
STUCK_COLOUR = "#1f4e9c"
SLIP_COLOUR = "#e07b00"
BEAM_COLOURS = ("#2b8a3e", "#862e9c")  # beam 1, beam 2 (the spans of a chain alternate them)
#: a passive, locked or free joint of a chain (neither pressed nor sized)
FIXED_COLOURS = {"passive": "#777777", "locked": "#000000", "free": "#ffffff"}
#: the highest frame rate a video is written at (players show about 50-60 frames a second)
MAX_RENDER_FPS = 50.0


def playback(dt: float) -> tuple[float, float]:
    """``(render_fps, slow_motion)`` for frames ``dt`` [s] apart: real time when ``1 / dt`` is at
    most ``MAX_RENDER_FPS``, else that rate and the factor ``1 / (dt MAX_RENDER_FPS)``."""
    fps = min(1.0 / dt, MAX_RENDER_FPS)
    return fps, max(1.0 / (dt * fps), 1.0)


class Renderer:
    """Frames of the environments of one batch: the status line on top, the structure below it
    and the normal-force gauge on the right (its scale outside, right of the bar). The scene is
    drawn once; each frame moves its parts."""

    def __init__(self, batch: Any) -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.batch = batch
        self.figure = figure = Figure(figsize=(WIDTH / DPI, HEIGHT / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(figure)
        self.axes = figure.add_axes((0.02, 0.13, 0.83, 0.75))
        self.gauge = figure.add_axes((0.885, 0.13, 0.035, 0.75))
        self.status = figure.text(0.02, 0.975, "", fontsize=11, va="top", ha="left")
        _, slow_motion = playback(batch.dt)
        speed = "real time" if slow_motion == 1.0 else f"video {slow_motion:.3g}\u00d7 slow motion"
        figure.text(0.98, 0.975, speed, fontsize=9, va="top", ha="right", color="#666666")
        self.bar = self._gauge(self.gauge, batch.N_max)
        # a batch under the difference reward (``ShadowedBatch``) is drawn as the agent's batch
        self.chain = not isinstance(getattr(batch, "batch", batch), JointBatch)
        if self.chain:
            self._chain_scene(self.axes)
        elif batch.model is not None:
            self._beams_scene(self.axes)
        else:
            self._mass_scene(self.axes)

    def close(self) -> None:
        self.figure.clear()

    def frame(self, i: int) -> np.ndarray:
        """An (HEIGHT, WIDTH, 3) uint8 picture of environment ``i``."""
        batch = self.batch
        core = batch.core
        t = float(batch.steps[i] * batch.dt)
        if self.chain:
            forces, stuck_joints = core.applied[i], core.stuck[i]
            force, stuck = float(forces.max(initial=0.0)), bool(stuck_joints.all())
            colour = STUCK_COLOUR if stuck else SLIP_COLOUR
            fraction = float(core.energy[i] / batch.energy_ref[i])
            self._chain_frame(core.x[i], i, t, forces, stuck_joints)
            words = (f"N = {' / '.join(f'{f:.0f}' for f in forces)} N    E/E_ref = {fraction:6.3f}    "
                     f"{int(stuck_joints.sum())} of {len(stuck_joints)} joints stuck")
        else:
            force = float(core.applied_force[i])
            stuck = bool(core.stuck[i])
            colour = STUCK_COLOUR if stuck else SLIP_COLOUR
            fraction = float(core.energy[i] / core.energy_ref[i])
            if batch.model is not None:
                self._beams_frame(core.x[i], i, t, force, colour)
            else:
                self._mass_frame(core.x[i])
            words = f"N = {force:6.1f} N    E/E_ref = {fraction:6.3f}    {'STUCK' if stuck else 'slipping'}"
        self.status.set_text(f"t = {t:5.3f} s    {words}")
        self.status.set_color(colour)
        self.bar.set_height(min(force / batch.N_max, 1.0))
        self.bar.set_color(colour)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    @staticmethod
    def _gauge(gauge: Any, N_max: float) -> Any:
        (bar,) = gauge.bar([0], [0.0], width=1.0)
        gauge.set_ylim(0.0, 1.0)
        gauge.set_xlim(-0.5, 0.5)
        gauge.set_xticks([])
        gauge.yaxis.tick_right()
        gauge.set_yticks([0.0, 0.5, 1.0], ["0", f"{N_max / 2:g}", f"{N_max:g}"], fontsize=8)
        gauge.set_xlabel("N [N]", fontsize=9)
        return bar

    def _beams_scene(self, ax: Any) -> None:
        p = self.batch.model.params
        ax.axhline(0.0, color="#bbbbbb", lw=0.8, zorder=0)
        self.stations = []
        self.beam_lines = []
        for beam, (start, span, points) in enumerate(((0.0, p.L1, 60), (p.L1, p.L2, 100)), start=1):
            s = np.linspace(0.0, span, points)
            colour = BEAM_COLOURS[beam - 1]
            (line,) = ax.plot(start + s, np.zeros(points), color=colour, lw=3)
            self.stations.append(s)
            self.beam_lines.append(line)
            ax.text(
                start + span / 2, 0.8, f"beam {beam} (L{beam} = {span:g} m)",
                color=colour, fontsize=9, ha="center", va="center",
            )
        for support in (0.0, p.L1, p.L1 + p.L2):
            ax.plot([support], [-0.06], marker="^", markersize=12, color="#777777")
        (self.joint,) = ax.plot([p.L1], [0.0], marker="o", markeredgecolor="black")
        ax.text(p.L1, -0.3, "friction joint", fontsize=8, ha="center", va="top", color="#444444")
        self.arrow = ax.annotate(
            "", xy=(0.0, 0.05), xytext=(0.0, 0.6), arrowprops={"arrowstyle": "->", "color": "red", "lw": 2}
        )
        ax.set_xlim(-0.1, p.L1 + p.L2 + 0.1)
        ax.set_ylim(-1.0, 1.0)
        ax.set_yticks([])
        ax.set_xlabel("position along the beams [m] (deflection exaggerated)", fontsize=9)

    def _beams_frame(self, x: np.ndarray, i: int, t: float, force: float, colour: str) -> None:
        batch = self.batch
        model = batch.model
        p = model.params
        scale = 0.4 / batch.output_scale[2]  # y1 at energy E_s is drawn 0.4 high
        for beam, (line, s) in enumerate(zip(self.beam_lines, self.stations, strict=True), start=1):
            line.set_ydata(model.deflection(x, beam, s) * scale)
        self.joint.set_markersize(8.0 + 22.0 * min(force / batch.N_max, 1.0))
        self.joint.set_color(colour)
        pulse = batch.pulse(i)
        active = pulse.amp != 0.0 and t < pulse.dur
        if active:
            at = pulse.x * (p.L1 if pulse.beam == 1 else p.L2) + (0.0 if pulse.beam == 1 else p.L1)
            self.arrow.xy = (at, 0.05)
            self.arrow.set_position((at, 0.6))
        self.arrow.set_visible(active)

    def _chain_scene(self, ax: Any) -> None:
        batch = self.batch
        model, params = batch.model, batch.params
        ends = np.concatenate([[0.0], np.cumsum(params.L)])
        ax.axhline(0.0, color="#bbbbbb", lw=0.8, zorder=0)
        self.stations, self.beam_lines = [], []
        for span, (start, length) in enumerate(zip(ends[:-1], params.L, strict=True)):
            s = np.linspace(0.0, length, 60)
            colour = BEAM_COLOURS[span % 2]
            (line,) = ax.plot(start + s, np.zeros(len(s)), color=colour, lw=3)
            self.stations.append(s)
            self.beam_lines.append(line)
            ax.text(start + length / 2, 0.8, f"span {span + 1}", color=colour, fontsize=9, ha="center")
        for support in ends:
            ax.plot([support], [-0.06], marker="^", markersize=12, color="#777777")
        self.joint_markers = []
        for j, kind in enumerate(params.kinds):
            (marker,) = ax.plot([ends[j + 1]], [0.0], marker="o", markeredgecolor="black", markersize=8,
                                color=FIXED_COLOURS.get(kind, SLIP_COLOUR))
            self.joint_markers.append(marker)
            ax.text(ends[j + 1], -0.3, f"joint {j + 1}\n{kind}", fontsize=8, ha="center", va="top",
                    color="#444444")
        self.arrow = ax.annotate(
            "", xy=(0.0, 0.05), xytext=(0.0, 0.6), arrowprops={"arrowstyle": "->", "color": "red", "lw": 2}
        )
        # the displacement at a response point of every span at the energy the paper's pulse leaves
        P_inv = np.linalg.inv(model.matrices[2])
        rows = batch._disp_rows
        self.deflection_scale = 0.4 / float(np.sqrt(2.0 * batch.energy_scale
                                                    * np.einsum("ij,jk,ik->i", rows, P_inv, rows).max()))
        self.span_starts = ends
        ax.set_xlim(-0.1, ends[-1] + 0.1)
        ax.set_ylim(-1.0, 1.0)
        ax.set_yticks([])
        ax.set_xlabel("position along the chain [m] (deflection exaggerated)", fontsize=9)

    def _chain_frame(self, x: np.ndarray, i: int, t: float, forces: np.ndarray, stuck: np.ndarray) -> None:
        batch = self.batch
        model, params = batch.model, batch.params
        q = x[: model.n]
        for span, (line, s) in enumerate(zip(self.beam_lines, self.stations, strict=True)):
            modes = slice(model.offsets[span], model.offsets[span + 1])
            line.set_ydata(model.shapes(span, s) @ q[modes] * self.deflection_scale)
        flags = dict(zip(model.friction.tolist(), stuck.tolist(), strict=True))
        pressed = dict(zip(model.active.tolist(), forces.tolist(), strict=True))
        for j, marker in enumerate(self.joint_markers):
            if j in flags:
                marker.set_color(STUCK_COLOUR if flags[j] else SLIP_COLOUR)
            if j in pressed:
                marker.set_markersize(8.0 + 22.0 * min(pressed[j] / batch.N_max, 1.0))
        span, fraction, amp, dur = batch._pulses[:, i]
        active = amp != 0.0 and t < dur
        if active:
            k = int(span) - 1
            at = self.span_starts[k] + fraction * params.L[k]
            self.arrow.xy = (at, 0.05)
            self.arrow.set_position((at, 0.6))
        self.arrow.set_visible(bool(active))

    def _mass_scene(self, ax: Any) -> None:
        from matplotlib.patches import Rectangle

        (self.spring,) = ax.plot([-2.0, -0.25], [0.0, 0.0], color="#777777", lw=2, ls=(0, (4, 2)))
        ax.text(-1.9, 0.08, "spring k, dashpot c", fontsize=9, color="#555555", ha="left", va="bottom")
        self.block = ax.add_patch(Rectangle((-0.25, -0.3), 0.5, 0.6, facecolor="#999999", edgecolor="black"))
        self.block_label = ax.text(0.0, 0.0, "m", fontsize=11, ha="center", va="center")
        ax.axhline(-0.32, color="#333333", lw=2)
        ax.text(
            0.0, -0.4, "friction interface, pressed with N", fontsize=9, color="#555", ha="center", va="top"
        )
        ax.set_xlim(-2.0, 2.0)
        ax.set_ylim(-1.0, 1.0)
        ax.set_yticks([])
        ax.set_xticks([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5])
        ax.set_xlabel("x / scale", fontsize=9)

    def _mass_frame(self, x: np.ndarray) -> None:
        position = float(np.clip(x[0] / self.batch.obs_scale[0], -1.5, 1.5))
        self.spring.set_xdata([-2.0, position - 0.25])
        self.block.set_x(position - 0.25)
        self.block_label.set_x(position)
