"""``render_mode="rgb_array"`` pictures: the deflected beams (or the SDOF mass), the joint coloured
by stick/slip and sized by the normal force, a normal-force gauge, and the time, force and energy
in words. Drawn with matplotlib's Agg canvas; one figure is kept and updated per renderer."""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.envs.batched import JointBatch

WIDTH, HEIGHT, DPI = 640, 320, 80
STUCK_COLOUR = "#1f4e9c"
SLIP_COLOUR = "#e07b00"


class Renderer:
    """Frames of the environments of one batch."""

    def __init__(self, batch: JointBatch) -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.batch = batch
        self.figure = Figure(figsize=(WIDTH / DPI, HEIGHT / DPI), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.add_axes((0.06, 0.12, 0.78, 0.62))
        self.gauge = self.figure.add_axes((0.89, 0.12, 0.04, 0.62))

    def close(self) -> None:
        self.figure.clear()

    def frame(self, i: int) -> np.ndarray:
        """An (HEIGHT, WIDTH, 3) uint8 picture of environment ``i``."""
        batch = self.batch
        core = batch.core
        x = core.x[i]
        force = float(core.applied_force[i])
        stuck = bool(core.stuck[i])
        t = float(batch.steps[i] * batch.dt)
        fraction = float(core.energy[i] / core.energy_ref[i])
        ax = self.axes
        ax.clear()
        if batch.model is not None:
            self._beams(ax, batch, x, i, t)
        else:
            self._mass(ax, batch, x)
        ax.set_title(
            f"t = {t:5.3f} s    N = {force:6.1f} N    E/E_ref = {fraction:6.3f}    "
            f"{'STUCK' if stuck else 'slipping'}",
            fontsize=11,
            loc="left",
            color=STUCK_COLOUR if stuck else SLIP_COLOUR,
        )
        gauge = self.gauge
        gauge.clear()
        gauge.bar([0], [force / batch.N_max], width=1.0, color=STUCK_COLOUR if stuck else SLIP_COLOUR)
        gauge.set_ylim(0.0, 1.0)
        gauge.set_xlim(-0.5, 0.5)
        gauge.set_xticks([])
        gauge.set_yticks([0.0, 0.5, 1.0], ["0", f"{batch.N_max / 2:g}", f"{batch.N_max:g} N"], fontsize=8)
        gauge.set_title("N", fontsize=10)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()

    def _beams(self, ax: Any, batch: JointBatch, x: np.ndarray, i: int, t: float) -> None:
        model = batch.model
        p = model.params
        scale = 0.4 / batch.output_scale[2]  # y1 at energy E_s is drawn 0.4 high
        s1 = np.linspace(0.0, p.L1, 60)
        s2 = np.linspace(0.0, p.L2, 100)
        w1 = model.deflection(x, 1, s1) * scale
        w2 = model.deflection(x, 2, s2) * scale
        ax.plot(s1, w1, color="#333333", lw=3)
        ax.plot(p.L1 + s2, w2, color="#333333", lw=3)
        ax.axhline(0.0, color="#bbbbbb", lw=0.8, zorder=0)
        for support in (0.0, p.L1, p.L1 + p.L2):
            ax.plot([support], [-0.06], marker="^", markersize=12, color="#777777")
        force = float(batch.core.applied_force[i])
        stuck = bool(batch.core.stuck[i])
        size = 8.0 + 22.0 * min(force / batch.N_max, 1.0)
        ax.plot(
            [p.L1],
            [0.0],
            marker="o",
            markersize=size,
            color=STUCK_COLOUR if stuck else SLIP_COLOUR,
            markeredgecolor="black",
        )
        pulse = batch.pulse(i)
        if pulse.amp != 0.0 and t < pulse.dur:
            at = pulse.x * (p.L1 if pulse.beam == 1 else p.L2) + (0.0 if pulse.beam == 1 else p.L1)
            ax.annotate(
                "", xy=(at, 0.05), xytext=(at, 0.6), arrowprops={"arrowstyle": "->", "color": "red", "lw": 2}
            )
        ax.set_xlim(-0.1, p.L1 + p.L2 + 0.1)
        ax.set_ylim(-1.0, 1.0)
        ax.set_yticks([])
        ax.set_xlabel("position along the beams [m] (deflection exaggerated)", fontsize=9)

    def _mass(self, ax: Any, batch: JointBatch, x: np.ndarray) -> None:
        position = float(np.clip(x[0] / batch.obs_scale[0], -1.5, 1.5))
        ax.plot([-2.0, position - 0.25], [0.0, 0.0], color="#777777", lw=2, ls=(0, (4, 2)))
        ax.add_patch(_rectangle(position - 0.25, -0.3, 0.5, 0.6))
        ax.axhline(-0.32, color="#333333", lw=2)
        ax.set_xlim(-2.0, 2.0)
        ax.set_ylim(-1.0, 1.0)
        ax.set_yticks([])
        ax.set_xlabel("x / scale", fontsize=9)


def _rectangle(x: float, y: float, w: float, h: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, facecolor="#999999", edgecolor="black")
