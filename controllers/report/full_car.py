"""The full-car report of ``ces-bench --full-car``: laws x scenarios on the four-corner car.

One command (``ces-bench --full-car --out DIR``) runs the full-car laws of
:mod:`controllers.full_car` and a passive sweep on the scenarios of
:func:`default_full_car_config` through :mod:`controllers.full_car_eval` and writes
``report.md``, ``index.html`` (self-contained), ``metrics.csv`` (one row per law or sweep
current, scenario and road), ``metrics.json`` (rows, summaries, paired intervals, the
laws' gains), ``config.json`` and the PNG figures.  Sections: ride on two-track ISO 8608
roads and a one-sided bump (Wk heave at the driver's seat and the centre of gravity, We
roll and pitch, the vibration total value, tyre load, travel), each law against the best
constant current of the sweep with its paired 95 % interval over the roads, and
handling (roll and pitch on braking, a step steer and a double lane change: peaks of
angle and rate, the largest tyre-load change), with figures.

May import :mod:`controllers` (the laws and the evaluation), :mod:`controllers.report.output`'s
table writers, :mod:`ces_env.common` and matplotlib (lazily).
"""

from __future__ import annotations

import base64
import html
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ces_env.common.files import (
    atomic_write_json,
    atomic_write_records_csv,
    atomic_write_text,
    make_out_dir,
    save_figure,
)
from ces_env.common.provenance import jsonable
from controllers.full_car import CornerGroundhook, FullCarLaw, HandlingSkyhook, ModalSkyhook
from controllers.full_car_eval import (
    FullCarRun,
    FullCarScenario,
    best_constant,
    evaluate_full_car,
    paired_change,
)
from controllers.full_car_lqr import FullCarClippedLQR
from controllers.protocol import reserved_test_seeds
from controllers.report.output import _CSS, _html_table, _md_table

#: Roads per scenario from which an interval is a claim (the goal's 10-20 roads).
CLAIM_ROADS = 10
#: Ride metrics of the tables: column -> (header, unit).
RIDE_COLUMNS: dict[str, tuple[str, str]] = {
    "wk_heave_seat_m_s2": ("Wk seat", "m/s^2"),
    "wk_heave_cg_m_s2": ("Wk CG", "m/s^2"),
    "we_roll_rad_s2": ("We roll", "rad/s^2"),
    "we_pitch_rad_s2": ("We pitch", "rad/s^2"),
    "vtv_seat_m_s2": ("VTV seat", "m/s^2"),
    "tyre_load_rms_ratio_mean": ("tyre load rms/F0", "-"),
    "travel_rms_m_max": ("travel rms max", "m"),
    "current_mean_a": ("mean current", "A"),
}
#: Handling metrics of the tables: column -> (header, unit, factor to the unit).
HANDLING_COLUMNS: dict[str, tuple[str, str, float]] = {
    "roll_rad_peak": ("peak roll", "deg", 180.0 / math.pi),
    "roll_rate_rad_s_peak": ("peak roll rate", "deg/s", 180.0 / math.pi),
    "pitch_rad_peak": ("peak pitch", "deg", 180.0 / math.pi),
    "pitch_rate_rad_s_peak": ("peak pitch rate", "deg/s", 180.0 / math.pi),
    "tyre_load_change_peak_max": ("peak tyre-load change/F0", "-", 1.0),
    "current_mean_a": ("mean current", "A", 1.0),
}
#: The ride metrics each law is compared on against its own best constant current.
PAIRED_METRICS = ("wk_heave_seat_m_s2", "we_roll_rad_s2", "tyre_load_rms_ratio_mean")


@dataclass(frozen=True)
class FullCarReportConfig:
    """What ``ces-bench --full-car`` runs.

    Attributes
    ----------
    title : str
        Report title.
    scenarios : tuple of FullCarScenario
        The scenarios (roads, bump, manoeuvres).
    seeds : tuple of int
        Road seeds of the ``road`` scenarios (default reserved test roads 40000-40002).
    sweep_currents_a : tuple of float
        The passive sweep [A]; its first and last are the softest and hardest settings.
    laws : tuple of str
        Keys of :data:`REPORT_LAWS`.
    agents : tuple of str
        Full-car agent bundles (``ces-train`` on ``ces_env/SemiActiveFullCar-v1``), played
        beside the laws (:class:`controllers.full_car_agent.FullCarAgentLaw`).
    """

    title: str = "Full car: semi-active laws on four CES corners"
    scenarios: tuple[FullCarScenario, ...] = ()
    seeds: tuple[int, ...] = ()
    sweep_currents_a: tuple[float, ...] = (0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.6)
    laws: tuple[str, ...] = ("modal_skyhook", "handling_skyhook", "corner_groundhook", "lqr")
    agents: tuple[str, ...] = ()


#: Laws the report can run, by name (default construction).
REPORT_LAWS: dict[str, Callable[[], FullCarLaw]] = {
    "modal_skyhook": ModalSkyhook, "handling_skyhook": HandlingSkyhook,
    "corner_groundhook": CornerGroundhook, "lqr": FullCarClippedLQR}


def default_full_car_config(fidelity: str = "map") -> FullCarReportConfig:
    """The shipped scenario set: class B, C, D roads, a one-sided bump, three manoeuvres.

    ISO 8608 class B at 25 m/s, C at 20 m/s and D at 15 m/s (two tracks, 10 s, the first
    1 s discarded); a 50 mm x 0.5 m cosine bump under the left wheels at 10 m/s; braking
    at 0.6 g from 25 m/s; the ISO 7401-style step steer (4 m/s^2 at 80 km/h); the ISO
    3888-1 double lane change at 50 km/h.  Three reserved test roads (40000-40002) per
    road scenario: a few minutes on a 2-core machine, intervals shown but no claim
    (fewer than :data:`CLAIM_ROADS` roads); ``benchmarks/full_car_goal.py`` makes the
    claims on 20.

    Parameters
    ----------
    fidelity : {"map", "linear", "dynamic"}
        Corner valve model.

    Returns
    -------
    FullCarReportConfig
    """
    f = fidelity
    return FullCarReportConfig(
        scenarios=(
            FullCarScenario("B-25mps", road_class="B", speed_m_s=25.0, fidelity=f),
            FullCarScenario("C-20mps", road_class="C", speed_m_s=20.0, fidelity=f),
            FullCarScenario("D-15mps", road_class="D", speed_m_s=15.0, fidelity=f),
            FullCarScenario("bump-left-10mps", kind="bump", speed_m_s=10.0, duration_s=3.0,
                            discard_s=0.0, bump_side="left", fidelity=f),
            FullCarScenario("braking-0.6g", kind="manoeuvre", manoeuvre="braking",
                            fidelity=f),
            FullCarScenario("step-steer-4mps2-80kmh", kind="manoeuvre",
                            manoeuvre="step_steer", fidelity=f),
            FullCarScenario("double-lane-change-50kmh", kind="manoeuvre",
                            manoeuvre="double_lane_change", fidelity=f),
        ),
        seeds=tuple(reserved_test_seeds(3)))


def _tiny_config(fidelity: str = "map") -> FullCarReportConfig:
    """A configuration for the tests only: 1 short road, a short step steer, one law."""
    return FullCarReportConfig(
        title="full-car report (tiny test configuration)",
        scenarios=(
            FullCarScenario("C-20mps", road_class="C", speed_m_s=20.0, duration_s=1.0,
                            discard_s=0.2, fidelity=fidelity),
            FullCarScenario("step-steer", kind="manoeuvre", manoeuvre="step_steer",
                            manoeuvre_args={"lead_in_s": 0.05, "hold_s": 0.3},
                            fidelity=fidelity),
        ),
        seeds=(40000,), sweep_currents_a=(0.3, 1.6), laws=("handling_skyhook",))


# ---------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------
def _mean(rows: Sequence[Mapping[str, Any]], scenario: str, law: str, metric: str) -> float:
    v = [float(r[metric]) for r in rows if r["scenario"] == scenario and r["law"] == law]
    return float(np.mean(v)) if v else math.nan


def _law_order(rows: Sequence[Mapping[str, Any]], scenario: str) -> list[str]:
    laws = list(dict.fromkeys(r["law"] for r in rows if r["scenario"] == scenario
                              and r["group"] == "law"))
    sweep = list(dict.fromkeys(r["law"] for r in rows if r["scenario"] == scenario
                               and r["group"] == "sweep"))
    return laws + sweep


def ride_table(rows: Sequence[Mapping[str, Any]], scenario: str
               ) -> tuple[list[str], list[list[str]]]:
    """Mean ride metrics per law and sweep current on one scenario.

    Parameters
    ----------
    rows : sequence of mapping
        :func:`controllers.full_car_eval.evaluate_full_car`'s rows.
    scenario : str
        Scenario name.

    Returns
    -------
    head, body : list
        Header and rows of strings.
    """
    head = ["law"] + [f"{h} [{u}]" for h, u in RIDE_COLUMNS.values()]
    body = [[law] + [f"{_mean(rows, scenario, law, m):.4g}" for m in RIDE_COLUMNS]
            for law in _law_order(rows, scenario)]
    return head, body


def handling_table(rows: Sequence[Mapping[str, Any]], scenario: str
                   ) -> tuple[list[str], list[list[str]]]:
    """Peak roll and pitch per law and sweep current on one manoeuvre.

    Parameters
    ----------
    rows : sequence of mapping
        :func:`controllers.full_car_eval.evaluate_full_car`'s rows.
    scenario : str
        Scenario name.

    Returns
    -------
    head, body : list
        Header and rows of strings.
    """
    head = ["law"] + [f"{h} [{u}]" for h, u, _ in HANDLING_COLUMNS.values()]
    body = [[law] + [f"{f * _mean(rows, scenario, law, m):.4g}"
                     for m, (_, _, f) in HANDLING_COLUMNS.items()]
            for law in _law_order(rows, scenario)]
    return head, body


def paired_table(rows: Sequence[Mapping[str, Any]], scenario: str, laws: Sequence[str]
                 ) -> tuple[list[str], list[list[str]], list[dict[str, Any]]]:
    """Each law against the best constant current of each metric, paired over the roads.

    Parameters
    ----------
    rows : sequence of mapping
        :func:`controllers.full_car_eval.evaluate_full_car`'s rows.
    scenario : str
        Scenario name.
    laws : sequence of str
        The laws compared.

    Returns
    -------
    head, body : list
        Header and rows of strings (``change [low, high]`` in %).
    records : list of dict
        The :func:`~controllers.full_car_eval.paired_change` figures with ``law``,
        ``metric`` and ``best_constant``.
    """
    head = ["law"] + [f"{RIDE_COLUMNS[m][0]} vs best constant" for m in PAIRED_METRICS]
    body, records = [], []
    best = {m: best_constant(rows, scenario, m)[0] for m in PAIRED_METRICS}
    for law in laws:
        cells = [law]
        for m in PAIRED_METRICS:
            pc = paired_change(rows, scenario, law, best[m], m)
            records.append({"scenario": scenario, "law": law, "metric": m,
                            "best_constant": best[m], **pc})
            ci = ("" if math.isnan(pc["low"]) else
                  f" [{100 * pc['low']:+.1f}, {100 * pc['high']:+.1f}]")
            cells.append(f"{100 * pc['change']:+.1f} %{ci} ({best[m][8:-1]} A)")
        body.append(cells)
    return head, body, records


# ---------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _ride_figure(rows, scenarios, laws, path: Path) -> Path:
    plt = _plt()
    metrics = ("wk_heave_seat_m_s2", "we_roll_rad_s2", "tyre_load_rms_ratio_mean")
    fig, axes = plt.subplots(1, len(metrics), figsize=(13, 3.8))
    names = list(laws) + ["best constant"]
    x = np.arange(len(scenarios))
    w = 0.8 / len(names)
    for ax, m in zip(axes, metrics, strict=True):
        for k, law in enumerate(names):
            vals = []
            for s in scenarios:
                name = best_constant(rows, s.name, m)[0] if law == "best constant" else law
                vals.append(_mean(rows, s.name, name, m))
            ax.bar(x + (k - (len(names) - 1) / 2) * w, vals, w, label=law,
                   color="0.6" if law == "best constant" else None)
        ax.set_xticks(x, [s.name for s in scenarios], rotation=15, fontsize=8)
        ax.set_title(f"{RIDE_COLUMNS[m][0]} [{RIDE_COLUMNS[m][1]}]", fontsize=10)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


def _manoeuvre_figure(runs: Mapping[tuple[str, str], FullCarRun], scenario: FullCarScenario,
                      laws: Sequence[str], path: Path) -> Path:
    plt = _plt()
    roll = scenario.manoeuvre != "braking"
    q, rate = (("roll_rad", "roll_rate_rad_s") if roll else ("pitch_rad", "pitch_rate_rad_s"))
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
    for law in laws:
        run = runs[(law, scenario.name)]
        t = np.arange(run.signals[q].shape[0]) * scenario.control_period_s
        axes[0].plot(t, np.degrees(run.signals[q][:, 0]), label=law, lw=1)
        axes[1].plot(t, np.degrees(run.signals[rate][:, 0]), lw=1)
        axes[2].plot(t, run.signals["current_a"][:, 0].mean(axis=1), lw=1)
    a = run.signals["lateral_acceleration_m_s2" if roll else "longitudinal_acceleration_m_s2"]
    ax2 = axes[0].twinx()
    ax2.plot(t, a, color="0.7", lw=0.8, ls="--")
    ax2.set_ylabel(("a_y" if roll else "a_x") + " [m/s^2] (dashed)", fontsize=8)
    axes[0].set_ylabel(f"{q.split('_')[0]} [deg]")
    axes[1].set_ylabel(f"{q.split('_')[0]} rate [deg/s]")
    axes[2].set_ylabel("mean current [A]")
    for ax in axes:
        ax.set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    fig.suptitle(scenario.name, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


# ---------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------
def _note(n_roads: int) -> str:
    if n_roads >= CLAIM_ROADS:
        return (f"{n_roads} reserved test roads: paired 95 % bootstrap intervals over the "
                "roads (controllers.protocol.paired_ratio_ci).")
    return (f"only {n_roads} road(s) per road scenario, fewer than {CLAIM_ROADS}: the "
            "intervals are shown but are no claim (benchmarks/full_car_goal.py measures "
            "the goals on 20 reserved test roads).")


def run_full_car_report(out: str | Path, *, overwrite: bool = False,
                        config: FullCarReportConfig | None = None,
                        progress: Callable[[str], None] | None = None,
                        argv: Sequence[str] = ("ces-bench", "--full-car")) -> dict[str, Any]:
    """Run the full-car report and write its files (module docstring).

    Parameters
    ----------
    out : path-like
        Output directory (the rule of :func:`ces_env.common.files.check_out_dir`).
    overwrite : bool
        Replace the files of a non-empty directory.
    config : FullCarReportConfig, optional
        Default :func:`default_full_car_config`.
    progress : callable, optional
        Called with one line per finished run.
    argv : sequence of str
        The command line, recorded in the report.

    Returns
    -------
    dict
        The content of ``metrics.json``.
    """
    cfg = default_full_car_config() if config is None else config
    t0 = time.perf_counter()
    out = make_out_dir(out, overwrite)
    laws = [REPORT_LAWS[n]() for n in cfg.laws]
    if cfg.agents:
        from controllers.full_car_agent import load_full_car_agent

        laws += [load_full_car_agent(path) for path in cfg.agents]
    law_names = [law.name for law in laws]
    rows, runs = evaluate_full_car(laws, cfg.scenarios, cfg.seeds,
                                   sweep_currents_a=cfg.sweep_currents_a, keep_signals=True,
                                   progress=progress)
    soft = f"passive_{cfg.sweep_currents_a[0]:.2f}A"
    hard = f"passive_{cfg.sweep_currents_a[-1]:.2f}A"
    ride = [s for s in cfg.scenarios if s.kind != "manoeuvre"]
    man = [s for s in cfg.scenarios if s.kind == "manoeuvre"]
    n_roads = len(cfg.seeds)
    paired: list[dict[str, Any]] = []
    blocks: list[tuple[str, str, Any]] = []  # (level, title, table or text)
    blocks.append(("h2", "Ride", _note(n_roads)))
    for s in ride:
        blocks.append(("h3", f"{s.name} (mean over {n_roads if s.uses_seeds else 1} "
                       "road(s))", ride_table(rows, s.name)))
        if s.uses_seeds:
            head, body, rec = paired_table(rows, s.name, law_names)
            paired += rec
            blocks.append(("p", "", "Change of each law against the best constant current "
                           "of the sweep for that metric on the same roads, with its paired "
                           "95 % interval: " + _note(n_roads)))
            blocks.append(("table", "", (head, body)))
    blocks.append(("h2", "Handling: roll and pitch on manoeuvres", (
        "Flat road, deterministic inputs (one run per law). Roll and roll rate on the step "
        f"steer and the double lane change, pitch on braking; {soft} is the softest "
        f"setting, {hard} the hardest.")))
    handling: dict[str, Any] = {}
    for s in man:
        blocks.append(("h3", s.name, handling_table(rows, s.name)))
        key = "pitch_rate_rad_s_peak" if s.manoeuvre == "braking" else "roll_rate_rad_s_peak"
        handling[s.name] = {law: {"peak_rate": _mean(rows, s.name, law, key),
                                  "vs_softest": _mean(rows, s.name, law, key)
                                  / _mean(rows, s.name, soft, key) - 1.0}
                            for law in law_names}
    figs: dict[str, Path] = {}
    if ride:
        figs["Ride: seat Wk, We roll, tyre load per scenario"] = _ride_figure(
            rows, ride, law_names, out / "fig_ride.png")
    for s in man:
        figs[f"Handling: {s.name}"] = _manoeuvre_figure(
            {**runs, **_passive_runs(cfg, s, soft, hard)}, s, law_names + [soft, hard],
            out / f"fig_{s.name}.png")
    wall = time.perf_counter() - t0
    meta = {"title": cfg.title, "command": " ".join(argv), "wall_s": wall,
            "fidelity": sorted({s.fidelity for s in cfg.scenarios}), "roads": list(cfg.seeds),
            "claim": n_roads >= CLAIM_ROADS}
    laws_desc = [law.describe() for law in laws]
    data = {"meta": meta, "laws": laws_desc, "paired_vs_best_constant": paired,
            "handling": handling, "rows": rows}
    atomic_write_records_csv(out / "metrics.csv", rows)
    atomic_write_json(out / "metrics.json", jsonable(data))
    atomic_write_json(out / "config.json", jsonable(asdict(cfg)))
    _write_markdown(out / "report.md", meta, laws_desc, blocks, figs)
    _write_html(out / "index.html", meta, laws_desc, blocks, figs)
    return data


def _passive_runs(cfg: FullCarReportConfig, s: FullCarScenario, soft: str, hard: str
                  ) -> dict[tuple[str, str], FullCarRun]:
    """The softest and hardest settings' signals on a manoeuvre (for the traces)."""
    from controllers.full_car import PassiveConstantFullCar
    from controllers.full_car_eval import run_law

    return {(name, s.name): run_law(PassiveConstantFullCar(i), s)
            for name, i in ((soft, cfg.sweep_currents_a[0]), (hard, cfg.sweep_currents_a[-1]))}


def _facts(meta: Mapping[str, Any]) -> list[str]:
    return [f"command: {meta['command']}", f"corner fidelity: {', '.join(meta['fidelity'])}",
            f"road seeds (reserved test roads): {', '.join(map(str, meta['roads']))}",
            f"wall time: {meta['wall_s']:.0f} s",
            "oracle measurements (the true body rates, deflections and wheel velocities "
            "of controllers.full_car.measure_full_car); every corner is the quarter car's "
            "damper and CES valve (docs/model.md §14.1)"]


def _law_text(laws_desc: Sequence[Mapping[str, Any]]) -> list[str]:
    def fmt(v):
        if isinstance(v, list):
            return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    return [f"{d['name']} ({d['law']}): " + ", ".join(f"{k} = {fmt(v)}" for k, v in d.items()
                                                       if k not in ("name", "law"))
            for d in laws_desc]


def _write_markdown(path: Path, meta, laws_desc, blocks, figs) -> None:
    lines = [f"# {meta['title']}", ""] + [f"- {f}" for f in _facts(meta)] + ["", "## Laws", ""]
    lines += [f"- {t}" for t in _law_text(laws_desc)] + [""]
    for level, title, content in blocks:
        if level in ("h2", "h3"):
            lines += [f"{'#' * int(level[1])} {title}", ""]
            if isinstance(content, str):
                lines += [content, ""]
            else:
                lines += [_md_table(*content), ""]
        elif level == "p":
            lines += [content, ""]
        else:
            lines += [_md_table(*content), ""]
    lines += ["## Figures", ""]
    lines += [f"![{t}]({p.name})" for t, p in figs.items()]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _write_html(path: Path, meta, laws_desc, blocks, figs) -> None:
    esc = html.escape
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{esc(meta['title'])}</title><style>{_CSS}</style></head><body>",
             f"<h1>{esc(meta['title'])}</h1><ul>"]
    parts += [f"<li>{esc(f)}</li>" for f in _facts(meta)]
    parts += ["</ul><h2>Laws</h2><ul>"] + [f"<li>{esc(t)}</li>" for t in _law_text(laws_desc)]
    parts.append("</ul>")
    for level, title, content in blocks:
        if level in ("h2", "h3"):
            parts.append(f"<{level}>{esc(title)}</{level}>")
            parts.append(f"<p>{esc(content)}</p>" if isinstance(content, str)
                         else _html_table(*content))
        elif level == "p":
            parts.append(f"<p>{esc(content)}</p>")
        else:
            parts.append(_html_table(*content))
    for title, p in figs.items():
        b64 = base64.b64encode(p.read_bytes()).decode("ascii")
        parts.append(f"<h2>{esc(title)}</h2><img alt='{esc(title)}' "
                     f"src='data:image/png;base64,{b64}'>")
    parts.append("</body></html>")
    atomic_write_text(path, "".join(parts))


def main_full_car(out: str, overwrite: bool, progress: bool = True,
                  argv: Sequence[str] = ("ces-bench", "--full-car"),
                  agents: Sequence[str] = ()) -> int:
    """``ces-bench --full-car``: write the full-car report and print its summary.

    Parameters
    ----------
    out : str
        Output directory.
    overwrite : bool
        Replace the files of a non-empty directory.
    progress : bool
        Print one line per finished run on stderr.
    argv : sequence of str
        The command line, recorded in the report.
    agents : sequence of str
        Full-car agent bundles to play beside the laws (``--agent PATH``).

    Returns
    -------
    int
        0 when written; 2 when the output directory or an agent bundle is refused.
    """
    import sys

    try:
        make_out_dir(out, overwrite)
    except FileExistsError as exc:
        print(f"ces-bench: {exc}", file=sys.stderr)
        return 2
    say = (lambda s: print("  " + s, file=sys.stderr, flush=True)) if progress else None
    cfg = default_full_car_config()
    if agents:
        from dataclasses import replace

        from controllers.agent import read_manifest

        try:
            for path in agents:
                read_manifest(path)  # a bad bundle is refused before any run
        except ValueError as exc:
            print(f"ces-bench: --agent {exc}", file=sys.stderr)
            return 2
        cfg = replace(cfg, agents=tuple(str(a) for a in agents))
    data = run_full_car_report(out, overwrite=True, config=cfg, progress=say, argv=argv)
    print(f"{data['meta']['title']}  ->  {out}/index.html")
    for rec in data["paired_vs_best_constant"]:
        ci = ("" if math.isnan(rec["low"]) else
              f" [{100 * rec['low']:+.1f}, {100 * rec['high']:+.1f}]")
        print(f"  {rec['scenario']}: {rec['law']} {rec['metric']} {100 * rec['change']:+.1f} %"
              f"{ci} vs {rec['best_constant']} ({rec['n_roads']} roads)")
    for sc, laws in data["handling"].items():
        print(f"  {sc}: peak rate vs softest: " + ", ".join(
            f"{law} {100 * v['vs_softest']:+.1f} %" for law, v in laws.items()))
    print(f"wall time {data['meta']['wall_s']:.0f} s")
    return 0


__all__ = ["FullCarReportConfig", "REPORT_LAWS", "default_full_car_config", "handling_table",
           "main_full_car", "paired_table", "ride_table", "run_full_car_report"]
