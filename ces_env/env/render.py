"""The ``rgb_array`` picture of the environment: car, damper, road and short traces."""

from __future__ import annotations

import numpy as np


def render_frame(history: list[tuple[float, ...]], dt: float, config) -> np.ndarray:
    """An RGB frame (H, W, 3) uint8 of the last state and the last 2 s of traces.

    Parameters
    ----------
    history : list of tuple
        Rows (z_s, z_u, z_r, current, body acceleration) [m, m, m, A, m/s^2], one per
        control step.
    dt : float
        Control period [s].
    config : EnvConfig
        The environment's configuration.

    Returns
    -------
    ndarray
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.6), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax_car = fig.add_axes((0.02, 0.08, 0.36, 0.86))
    ax_tr = fig.add_axes((0.48, 0.56, 0.5, 0.38))
    ax_cur = fig.add_axes((0.48, 0.1, 0.5, 0.38), sharex=ax_tr)
    zs, zu, zr = (history[-1][:3] if history else (0.0, 0.0, 0.0))
    scale = 3.0  # exaggerate motions so they can be seen
    body_y = 1.0 + scale * zs
    wheel_y = 0.35 + scale * zu
    road_y = 0.05 + scale * zr
    ax_car.add_patch(_rect(0.15, body_y, 0.7, 0.25, "#4a6fa5"))
    ax_car.add_patch(_rect(0.3, wheel_y - 0.1, 0.4, 0.2, "#333333"))
    xs = np.linspace(0.32, 0.32, 2)
    spring_y = np.linspace(wheel_y + 0.1, body_y, 12)
    ax_car.plot(xs[0] + 0.04 * (np.arange(12) % 2), spring_y, color="#888", lw=1.5)
    ax_car.plot([0.62, 0.62], [wheel_y + 0.1, (wheel_y + body_y) / 2 + 0.05], color="#c44",
                lw=5)
    ax_car.plot([0.62, 0.62], [(wheel_y + body_y) / 2 - 0.05, body_y], color="#c44", lw=2)
    ax_car.plot([0.0, 1.0], [road_y - 0.05, road_y - 0.05], color="#6b4", lw=3)
    ax_car.plot([0.5, 0.5], [road_y - 0.05, wheel_y - 0.1], color="#333", lw=1, ls=":")
    ax_car.set_xlim(0, 1)
    ax_car.set_ylim(-0.3, 1.6)
    ax_car.set_axis_off()
    ax_car.set_title("quarter car (motion x3)", fontsize=8)
    if history:
        h = np.asarray(history[-int(2.0 / dt):])
        t = (np.arange(len(h)) - len(h)) * dt
        ax_tr.plot(t, h[:, 0] * 1e3, label="body", lw=1)
        ax_tr.plot(t, h[:, 1] * 1e3, label="wheel", lw=1)
        ax_tr.plot(t, h[:, 2] * 1e3, label="road", lw=1)
        ax_tr.legend(fontsize=6, loc="upper left")
        ax_cur.plot(t, h[:, 3], color="#c44", lw=1)
    ax_tr.set_ylabel("z [mm]", fontsize=7)
    ax_cur.set_ylabel("current [A]", fontsize=7)
    ax_cur.set_xlabel("time [s]", fontsize=7)
    lo, hi = config.valve.solenoid.current_min_a, config.valve.solenoid.current_max_a
    ax_cur.set_ylim(lo - 0.05, hi + 0.05)
    for ax in (ax_tr, ax_cur):
        ax.tick_params(labelsize=6)
        ax.grid(True, alpha=0.3)
    canvas.draw()
    buf = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(buf[:, :, :3])


def _rect(x, y, w, h, color):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, color=color)
