"""The figures of the ``ces-bench`` report (matplotlib, Agg backend).

May import :mod:`controllers.report.config`, :mod:`~controllers.report.tables`,
:mod:`ces_env` and matplotlib (lazily); a :class:`~controllers.report.runner.BenchResult`
is only read.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ces_env import roads as _roads
from ces_env.common.files import save_figure
from ces_env.common.validation import choice
from ces_env.physics.valve import LPM
from ces_env.tools.frequency import plot_frequency_responses
from controllers.report.config import ScenarioSpec
from controllers.report.runner import BenchResult
from controllers.report.tables import INDEX_COLUMNS, index_spread


# =======================================================================================
# Figures
# =======================================================================================
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path, dpi=100)


def _colors(n: int) -> list:
    """``n`` controller colours from tab10 (tab20 beyond nine), without its greys: grey is
    the passive reference's colour in the traces and the sweep's in the Pareto plots."""
    plt = _plt()
    cmap = plt.get_cmap("tab10" if n <= 9 else "tab20")
    greys = {7} if cmap.N == 10 else {14, 15}
    palette = [cmap(k) for k in range(cmap.N) if k not in greys]
    return [palette[k % len(palette)] for k in range(n)]


def plot_index_bars(result: BenchResult, path: Path) -> Path:
    """Horizontal bars of the indices per controller, the reference line at 1.

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    path : Path
        The PNG written.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _plt()
    idx = result.indices()
    names = result.controller_names
    keys = [k for k in ("comfort", "road_holding", "travel", "event_vdv", "J_comfort",
                        "J_road_holding")
            if any(math.isfinite(idx[n][k]) for n in names)]
    fig, axes = plt.subplots(1, max(len(keys), 1), figsize=(3.0 * max(len(keys), 1) + 1.5,
                                                           0.32 * len(names) + 1.6),
                             sharey=True, squeeze=False)
    y = np.arange(len(names))
    cols = _colors(len(names))
    spread = index_spread(result)
    for ax, k in zip(axes[0], keys, strict=False):
        v = np.array([idx[n][k] for n in names])
        ax.barh(y, np.nan_to_num(v, nan=0.0), color=cols)
        lo = np.array([spread[n].get(k, (math.nan,) * 3)[0] for n in names])
        hi = np.array([spread[n].get(k, (math.nan,) * 3)[1] for n in names])
        ok = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(v) & (hi > lo)
        if ok.any():
            ax.errorbar(v[ok], y[ok], xerr=np.vstack([v[ok] - np.minimum(lo[ok], v[ok]),
                                                      np.maximum(hi[ok], v[ok]) - v[ok]]),
                        fmt="none", ecolor="k", elinewidth=0.8, capsize=2)
        ax.axvline(1.0, color="k", lw=0.8, ls="--")
        ax.set_title(INDEX_COLUMNS[k][0], fontsize=9)
        ax.grid(True, axis="x", alpha=0.3)
        ax.tick_params(labelsize=8)
    axes[0, 0].set_yticks(y, names)
    axes[0, 0].invert_yaxis()
    fig.suptitle("Indices relative to the passive reference (dashed = 1; lower is better; "
                 "whiskers: min-max of the index over the road seeds)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_scenario_bars(result: BenchResult, path: Path) -> Path:
    """Grouped bars per scenario: Wk RMS, dynamic tyre load ratio, dynamic travel (RMS of
    the deflection about its mean) and ride-height change (mean deflection).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    path : Path
        The PNG written.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _plt()
    names = result.controller_names
    scens = [s.name for s in result.config.scenarios]
    metrics = [("awk_rms_m_s2", "a_wk RMS [m/s^2]", 1.0),
               ("tyre_load_rms_ratio", "RMS F_dyn / F_static [-]", 1.0),
               ("travel_dynamic_rms_m", "dyn. travel RMS\n(about the mean) [mm]", 1e3),
               ("ride_height_change_m", "ride-height change\n(mean defl., - = down) [mm]",
                1e3)]
    fig, axes = plt.subplots(len(metrics), 1, figsize=(max(8.0, 1.1 * len(scens) + 3), 10.5),
                             sharex=True)
    x = np.arange(len(scens))
    w = 0.8 / max(len(names), 1)
    cols = _colors(len(names))
    for ax, (m, label, scale) in zip(np.atleast_1d(axes), metrics, strict=True):
        for k, n in enumerate(names):
            v = [scale * result.mean(m, n, s) for s in scens]
            ax.bar(x - 0.4 + (k + 0.5) * w, np.nan_to_num(v, nan=0.0), w, color=cols[k],
                   label=n)
        ref = [scale * result.mean(m, result.config.reference_name, s) for s in scens]
        ax.hlines(ref, x - 0.42, x + 0.42, colors="k", lw=1.2,
                  label=f"passive {result.config.reference_current_a:g} A (reference)")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
        if m == "ride_height_change_m":
            ax.axhline(0.0, color="k", lw=0.6)
    np.atleast_1d(axes)[-1].set_xticks(x, scens, rotation=20, fontsize=8)
    handles, labels = np.atleast_1d(axes)[0].get_legend_handles_labels()
    _legend_right(fig, handles, labels)
    fig.suptitle("Mean over seeds per scenario", fontsize=10)
    return _save(fig, path)


def _legend_right(fig, handles, labels, width_in: float = 2.3, **kw) -> None:
    """A figure legend in a column of its own right of the axes (never over the data):
    the figure is widened by ``width_in`` [in] and the axes laid out left of it."""
    w, h = fig.get_size_inches()
    fig.set_size_inches(w + width_in, h)
    fig.tight_layout(rect=(0.0, 0.0, w / (w + width_in), 0.97))
    fig.legend(handles, labels, loc="center left", bbox_to_anchor=(w / (w + width_in), 0.5),
               fontsize=kw.pop("fontsize", 7), frameon=False, **kw)


#: The two Pareto plots: ``against`` -> (index key, per-scenario metric, index-axis label,
#: metric-axis label, title).
PARETO_AXES: dict[str, tuple[str, str, str, str, str]] = {
    "road_holding": ("road_holding", "tyre_load_rms_ratio", "road-holding index [-]",
                     "RMS F_dyn / F_static [-]", "Comfort vs road holding"),
    "travel": ("travel", "travel_dynamic_rms_m", "dynamic-travel index [-]",
               "dynamic travel RMS, std of deflection [m]",
               "Comfort vs dynamic travel (RMS of the deflection about its mean)"),
}


def plot_pareto(result: BenchResult, path: Path, against: str = "road_holding") -> Path:
    """Comfort vs road holding or vs dynamic travel: the controllers as points against
    the passive sweep drawn as a curve (its constant currents joined in current order).

    Parameters
    ----------
    result : BenchResult
    path : Path
        The PNG written.
    against : {"road_holding", "travel"}
        The abscissa (:data:`PARETO_AXES`): the road-holding index and the RMS dynamic
        tyre load ratio, or the travel index and the dynamic travel
        ``travel_dynamic_rms_m`` (the RMS of the deflection about its own mean, so the
        ride-height change is left out).

    Notes
    -----
    The first panel uses the indices over the random-road scenarios; one panel per
    scenario follows (absolute values, mean over seeds).
    """
    against = choice("against", against, tuple(PARETO_AXES))
    key, metric, idx_label, metric_label, title_text = PARETO_AXES[against]
    plt = _plt()
    cfg = result.config
    idx = result.indices()
    names = result.controller_names
    sweep = sorted(zip(cfg.sweep_currents_a, cfg.sweep_names, strict=True))
    panels: list[tuple[str, str | None]] = []
    if any(not s.is_event for s in cfg.scenarios):
        panels.append(("random roads (indices)", None))
    panels += [(s.name, s.name) for s in cfg.scenarios]
    ncol = min(3, len(panels))
    nrow = int(math.ceil(len(panels) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.7 * nrow + 0.8),
                             squeeze=False)
    cols = _colors(len(names))
    markers = "osD^v<>pPX*h"

    def xy(n: str, scen: str | None) -> tuple[float, float]:
        """(abscissa, comfort) of run ``n``: indices, or means over seeds on ``scen``."""
        if scen is None:
            return idx[n][key], idx[n]["comfort"]
        return result.mean(metric, n, scen), result.mean("awk_rms_m_s2", n, scen)

    for ax, (title, scen) in zip(axes.flat, panels, strict=False):
        ax.set_xlabel(idx_label if scen is None else metric_label, fontsize=8)
        ax.set_ylabel("comfort index [-]" if scen is None else "a_wk RMS [m/s^2]", fontsize=8)
        curve = [xy(n, scen) for _, n in sweep]
        xs, ys = [p[0] for p in curve], [p[1] for p in curve]
        ax.plot(xs, ys, "-", color="0.45", lw=1.5, marker=".", ms=6, zorder=1,
                label="passive sweep (constant currents)")
        for (i, _), xv, yv in zip(sweep, xs, ys, strict=True):
            if math.isfinite(xv) and math.isfinite(yv):
                ax.annotate(f"{i:g} A", (xv, yv), fontsize=6, color="0.35",
                            xytext=(3, 2), textcoords="offset points")
        for k, n in enumerate(names):
            xv, yv = xy(n, scen)
            ax.plot(xv, yv, markers[k % len(markers)], color=cols[k], ms=7, zorder=3,
                    label=n, mec="k", mew=0.5)
        ax.set_title(title, fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_axis_off()
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(6, len(labels)), fontsize=7)
    fig.suptitle(f"{title_text}\ndown-left is better; grey curve: the passive sweep, its "
                 "constant currents joined in current order", fontsize=10)
    height = fig.get_figheight()
    fig.tight_layout(rect=(0, 0.04 + 0.02 * math.ceil(len(labels) / 6), 1,
                           1.0 - 0.5 / height))
    return _save(fig, path)


def plot_traces(result: BenchResult, scenario: ScenarioSpec, path: Path) -> Path:
    """Time traces of a trace scenario (first seed) as small multiples: one row per
    controller, one column per signal (body acceleration, dynamic tyre load ratio,
    deflection, current), the passive reference in grey in every panel, the road on top;
    the axes of a column are shared.

    Parameters
    ----------
    result : BenchResult
        The benchmark's result, with the scenario's kept time series.
    scenario : ScenarioSpec
        The scenario; an event road is shown around its event (the road's lead-in
        distance over its speed), another road from the end of the discarded start.
    path : Path
        The PNG written.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _plt()
    cfg = result.config
    seed = scenario.seeds[0]
    road = scenario.scenario.road
    speed = float(road.get("speed_m_s", 20.0))
    load = result.env_configs[scenario.name]["car_params"]
    static = (load["sprung_mass_kg"] + load["unsprung_mass_kg"]) * 9.81
    panels = [("body_acceleration_m_s2", "body acc. [m/s^2]", 1.0),
              ("tyre_force_dynamic_n", "F_dyn / F_static [-]", 1.0 / static),
              ("deflection_m", "deflection [mm]", 1e3),
              ("current_a", "current [A]", 1.0)]
    names = [n for n in result.controller_names if (n, scenario.name, seed) in result.series]
    ref = result.series.get((cfg.reference_name, scenario.name, seed))
    if scenario.is_event:
        t_event = _roads.DEFAULT_LEAD_IN_M / speed
        lo, hi = t_event - 0.3, t_event + 1.5
    else:
        lo = scenario.scenario.discard_s
        hi = min(scenario.scenario.duration_s, lo + 2.0)
    ncol = len(panels)
    nrow = len(names) + 1
    fig = plt.figure(figsize=(2.9 * ncol + 1.0, 1.25 * nrow + 1.3))
    gs = fig.add_gridspec(nrow, ncol, height_ratios=[0.8] + [1.0] * len(names))
    road_ax = fig.add_subplot(gs[0, :])
    cols = _colors(len(result.controller_names))
    colour = dict(zip(result.controller_names, cols, strict=True))
    first = [None] * ncol
    drawn_road = False
    for i, n in enumerate(names, start=1):
        ser = result.series[(n, scenario.name, seed)]
        t = ser["t_s"]
        m = (t >= lo) & (t <= hi)
        if not drawn_road:
            road_ax.plot(t[m], 1e3 * ser["road_height_m"][m], "k-", lw=1.0)
            drawn_road = True
        for j, (key, label, scale) in enumerate(panels):
            ax = fig.add_subplot(gs[i, j], sharex=road_ax, sharey=first[j])
            first[j] = first[j] or ax
            if ref is not None:
                tr = ref["t_s"]
                mr = (tr >= lo) & (tr <= hi)
                ax.plot(tr[mr], scale * ref[key][mr], color="0.65", lw=0.9)
            ax.plot(t[m], scale * ser[key][m], color=colour[n], lw=0.9)
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=6)
            if i == 1:
                ax.set_title(label, fontsize=8)
            if j == 0:
                ax.set_ylabel(n, fontsize=7, rotation=0, ha="right", va="center")
            if i < nrow - 1:
                ax.tick_params(labelbottom=False)
            else:
                ax.set_xlabel("time [s]", fontsize=7)
    road_ax.set_ylabel("road [mm]", fontsize=7, rotation=0, ha="right", va="center")
    road_ax.tick_params(labelsize=6, labelbottom=False)
    road_ax.grid(True, alpha=0.3)
    grey = (f"grey: passive {cfg.reference_current_a:.2f} A (the reference)"
            if ref is not None else "")
    fig.suptitle(f"{scenario.name}: time traces (seed {seed}, {scenario.scenario.fidelity} "
                 f"fidelity), one row per controller; {grey}; shared axes per column",
                 fontsize=9)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.98))
    return _save(fig, path)


def plot_valve_map(smap, path: Path) -> Path:
    """The steady p(Q, i) map used by the ``map`` fidelity and the inverse valve map: one
    curve per current, coloured by the current (a colour bar, not a legend).

    Parameters
    ----------
    smap : ces_env.physics.reduction.SteadyMap
        The steady map (``currents_a``, ``q_m3_s``, ``dp_pa``, ``params_hash``).
    path : Path
        The PNG written.

    Returns
    -------
    Path
        ``path``.
    """
    plt = _plt()
    import matplotlib as mpl

    currents = np.asarray(smap.currents_a, float)
    fig, ax = plt.subplots(figsize=(7.6, 4.4))
    norm = mpl.colors.Normalize(vmin=float(currents.min()), vmax=float(currents.max()))
    cmap = plt.get_cmap("viridis")
    for k, i in enumerate(currents):
        ax.plot(smap.q_m3_s / LPM, smap.dp_pa[k] / 1e5, color=cmap(0.95 * norm(i)), lw=1.3)
    ax.set_xlabel("flow Q [L/min]")
    ax.set_ylabel("pressure drop [bar]")
    ax.set_title(f"Steady valve map p(Q, i), {currents.size} currents (hash "
                 f"{smap.params_hash})", fontsize=9)
    ax.grid(True, alpha=0.3)
    sm = mpl.cm.ScalarMappable(norm=norm, cmap=mpl.colors.ListedColormap(
        cmap(np.linspace(0.0, 0.95, 256))))
    bar = fig.colorbar(sm, ax=ax, pad=0.02)
    bar.set_label("solenoid current i [A]")
    fig.tight_layout()
    return _save(fig, path)


def make_figures(result: BenchResult, out: Path) -> dict[str, Path]:
    """Write every figure of the report into ``out``; name -> path (``title`` key order).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    out : Path
        The directory the PNG files are written into (it must exist).

    Returns
    -------
    dict of str to Path
        Figure title -> file, in the order the report shows them.
    """
    figs: dict[str, Path] = {}
    figs["Indices, bar chart"] = plot_index_bars(result, out / "bars_indices.png")
    figs["Metrics per scenario"] = plot_scenario_bars(result, out / "bars_scenarios.png")
    figs["Comfort vs road holding (Pareto)"] = plot_pareto(result, out / "pareto.png")
    figs["Comfort vs dynamic travel (Pareto)"] = plot_pareto(result, out / "pareto_travel.png",
                                                             against="travel")
    for s in result.config.scenarios:
        if s.traces and any(k[1] == s.name for k in result.series):
            figs[f"Time traces: {s.name}"] = plot_traces(result, s,
                                                         out / f"traces_{_slug(s.name)}.png")
    if result.frequency:
        fs = result.config.frequency
        ref = result.config.reference_name
        shown = [r for n, r in result.frequency.items()
                 if n != ref or not _reference_among_controllers(result)]
        figs["Variance gain"] = plot_frequency_responses(
            shown, out / "variance_gain.png",
            title=f"variance gain, {fs.fidelity} fidelity, sine {fs.amplitude_m * 1e3:g} mm "
                  f"at {fs.speed_m_s:g} m/s")
    if result.valve_map is not None:
        figs["Valve p-Q map"] = plot_valve_map(result.valve_map, out / "valve_pq_map.png")
    return figs


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)




def _reference_among_controllers(result: BenchResult) -> bool:
    """True when a configured passive controller runs at the reference current."""
    ref = result.config.reference_current_a
    for n in result.controller_names:
        p = result.controller_params.get(n, {})
        if p.get("class") != "PassiveConstant" or n not in result.frequency:
            continue
        cur, rng = p.get("current_a"), p.get("current_range_a") or [math.nan, math.nan]
        i = rng[0] if cur == "softest" else rng[1] if cur == "hardest" else cur
        if isinstance(i, int | float) and abs(float(i) - ref) < 1e-9:
            return True
    return False
