"""The numbers of the ``ces-bench`` report: indices per controller and the tables.

:func:`compute_indices` (the indices of :data:`INDEX_COLUMNS`,
relative to the passive reference), :func:`best_of`, and the cells of the indices table,
the terminal summary and the per-scenario tables, which the files and figures print.  May
import :mod:`ces_env.metrics` and
:mod:`ces_env.tools.frequency`; a :class:`~controllers.report.runner.BenchResult` is only
read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ces_env.metrics import comfort_label
from ces_env.tools.frequency import band_indices

if TYPE_CHECKING:
    from controllers.report.runner import BenchResult

#: Index columns of the summary: key -> (heading, unit / meaning).
INDEX_COLUMNS: dict[str, tuple[str, str]] = {
    "comfort": ("comfort", "Wk RMS / ref., random roads"),
    "road_holding": ("road hold.", "RMS F_dyn/F_st / ref., random roads"),
    "travel": ("travel", "dynamic travel, the RMS of the deflection about its own mean "
                         "(travel_dynamic_rms_m, ride-height change left out) / ref., "
                         "random roads"),
    "event_vdv": ("event VDV", "VDV / ref., bump and pothole"),
    "J_comfort": ("J_comfort", "variance-gain band index 0.5-4 Hz"),
    "J_road_holding": ("J_road", "variance-gain band index 4-20 Hz"),
    "awk_rms_m_s2": ("a_wk [m/s^2]", "mean Wk RMS, random roads"),
    "current_rms_a": ("i_rms [A]", "mean RMS current, all scenarios"),
}
#: Columns of the per-scenario tables: metric -> (heading, scale, format)
#: (:func:`ces_env.metrics.ride_metrics`: ``deflection_rms_m`` is measured from the static
#: ride height and so is ``sqrt(travel_dynamic_rms_m^2 + ride_height_change_m^2)``;
#: ``ride_height_change_m`` is the mean deflection, negative when packed down;
#: ``travel_bump_usage`` the peak compression over the bump clearance).  One precision per
#: quantity: the value times ``scale`` in ``format``; ``"count"``: integers per road.
SCENARIO_COLUMNS: dict[str, tuple[str, float, str]] = {
    "awk_rms_m_s2": ("a_wk RMS [m/s^2]", 1.0, ".3f"),
    "vdv_m_s175": ("VDV [m/s^1.75]", 1.0, ".2f"),
    "acc_peak_m_s2": ("peak acc. [m/s^2]", 1.0, ".2f"),
    "tyre_load_rms_ratio": ("F_dyn/F_st RMS [-]", 1.0, ".3f"),
    "tyre_share_below_10pct": ("time F<0.1F_st [%]", 100.0, ".1f"),
    "liftoff_events": ("lift-offs per road", 1.0, "count"),
    "deflection_rms_m": ("defl. RMS [mm]", 1e3, ".1f"),
    "travel_dynamic_rms_m": ("dyn. travel RMS [mm]", 1e3, ".1f"),
    "ride_height_change_m": ("ride-height change [mm]", 1e3, "+.1f"),
    "deflection_max_m": ("defl. max [mm]", 1e3, ".1f"),
    "travel_bump_usage": ("bump-travel usage [-]", 1.0, ".2f"),
    "end_stop_hits": ("end-stop hits per road", 1.0, "count"),
    "current_rms_a": ("i RMS [A]", 1.0, ".2f"),
    "solenoid_power_mean_w": ("P_sol [W]", 1.0, ".2f"),
    "damper_power_mean_w": ("P_damper [W]", 1.0, ".1f"),
}
#: Metric -> heading of the per-scenario tables (the columns of :data:`SCENARIO_COLUMNS`).
SCENARIO_METRICS: dict[str, str] = {k: v[0] for k, v in SCENARIO_COLUMNS.items()}
#: The per-scenario tables, one per group of columns (so that each fits a laptop screen).
SCENARIO_GROUPS: dict[str, tuple[str, ...]] = {
    "comfort": ("awk_rms_m_s2", "vdv_m_s175", "acc_peak_m_s2"),
    "road holding": ("tyre_load_rms_ratio", "tyre_share_below_10pct", "liftoff_events"),
    "suspension travel": ("deflection_rms_m", "travel_dynamic_rms_m", "ride_height_change_m",
                          "deflection_max_m", "travel_bump_usage", "end_stop_hits"),
    "valve and power": ("current_rms_a", "solenoid_power_mean_w", "damper_power_mean_w"),
}
#: Scenario-table metrics whose best is the lowest (``ride_height_change_m`` is signed, the
#: counts, the current and the powers are costs or events: not ranked).
LOWER_IS_BETTER = ("awk_rms_m_s2", "vdv_m_s175", "acc_peak_m_s2", "tyre_load_rms_ratio",
                   "tyre_share_below_10pct", "deflection_rms_m", "travel_dynamic_rms_m",
                   "deflection_max_m", "travel_bump_usage")
#: Decimals of every index (one precision for the quantity, in every table).
INDEX_DECIMALS = 3


def best_names(values: Mapping[str, float], fmt: str = f".{INDEX_DECIMALS}f",
               scale: float = 1.0) -> set[str]:
    """The names with the lowest value, judged on the values as printed.

    Nothing is best when fewer than two values are finite, when every value prints the
    same, or when the lowest prints as zero for more than one name (a tie at zero is "no
    event", not a ranking).

    Parameters
    ----------
    values : mapping of str to float
        Name -> value (NaN and non-numbers are left out).
    fmt : str
        The format the value is printed in (the comparison is on the printed number).
    scale : float
        Printed value = value x ``scale``.

    Returns
    -------
    set of str
    """
    shown = {n: float(format(scale * float(v), fmt)) for n, v in values.items()
             if isinstance(v, int | float) and math.isfinite(v)}
    if len(shown) < 2 or len(set(shown.values())) == 1:
        return set()
    lo = min(shown.values())
    best = {n for n, v in shown.items() if v == lo}
    if lo == 0.0 and len(best) > 1:
        return set()
    return best


#: Index keys computed from road runs (the others come from the variance gain on sine
#: roads, which have no road seed) -> (metric, relative to the reference, event roads:
#: True the events, False the random roads, None all scenarios); the one definition
#: :func:`compute_indices` and :func:`index_spread` both read.
_SEEDED_INDICES: dict[str, tuple[str, bool, bool | None]] = {
    "comfort": ("awk_rms_m_s2", True, False),
    "road_holding": ("tyre_load_rms_ratio", True, False),
    "travel": ("travel_dynamic_rms_m", True, False),
    "event_vdv": ("vdv_m_s175", True, True),
    "awk_rms_m_s2": ("awk_rms_m_s2", False, False),
    "current_rms_a": ("current_rms_a", False, None),
}


def compute_indices(result: BenchResult) -> dict[str, dict[str, float]]:
    """Indices per controller and for the sweep (see :mod:`controllers.report`).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.

    Returns
    -------
    dict
        ``name -> {index key of INDEX_COLUMNS: value}``; NaN where not available.
    """
    cfg = result.config
    ref = cfg.reference_name
    names = result.controller_names + cfg.sweep_names

    def rel(metric, c, scens):
        vals = []
        for s in scens:
            r = result.mean(metric, ref, s)
            x = result.mean(metric, c, s)
            if r > 0 and math.isfinite(x):
                vals.append(x / r)
        return float(np.mean(vals)) if vals else math.nan

    def absmean(metric, c, scens):
        vals = [result.mean(metric, c, s) for s in scens]
        vals = [v for v in vals if math.isfinite(v)]
        return float(np.mean(vals)) if vals else math.nan

    scens = {on_events: [s.name for s in cfg.scenarios
                         if on_events is None or s.is_event == on_events]
             for on_events in (False, True, None)}
    out = {}
    fref = result.frequency.get(ref)
    for c in names:
        d = {key: math.nan for key in INDEX_COLUMNS}  # J_*: from the variance gain below
        for key, (metric, relative, on_events) in _SEEDED_INDICES.items():
            d[key] = (rel if relative else absmean)(metric, c, scens[on_events])
        resp = result.frequency.get(c)
        if resp is not None and fref is not None:
            try:
                bi = band_indices(resp, fref)
                d["J_comfort"], d["J_road_holding"] = bi["comfort"], bi["road_holding"]
            except ValueError:
                pass
        out[c] = d
    return out


def best_of(indices: Mapping[str, Mapping[str, float]], names: Sequence[str]
            ) -> dict[str, set[str]]:
    """Per index column, the controller(s) with the lowest value as printed
    (:func:`best_names`: none when all print alike, or on a tie at zero).

    ``current_rms_a`` is not ranked (a cost, not a goal).

    Parameters
    ----------
    indices : mapping
        ``name -> {index key: value}``, as :func:`compute_indices` gives.
    names : sequence of str
        The controllers ranked.

    Returns
    -------
    dict of str to set of str
        Index key of :data:`INDEX_COLUMNS` -> the best names; empty where none is.
    """
    return {key: set() if key == "current_rms_a" else
            best_names({n: indices[n][key] for n in names})
            for key in INDEX_COLUMNS}


def _fmt(x: float, digits: int = INDEX_DECIMALS) -> str:
    """An index (or a mean) with ``digits`` decimals; ``-`` where not finite."""
    if not isinstance(x, int | float) or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}"


def _values(result: BenchResult) -> dict[tuple[str, str, int], dict[str, Any]]:
    return {(r["controller"], r["scenario"], int(r["seed"])): r for r in result.rows}


def _metric(rows: Mapping[tuple[str, str, int], Mapping[str, Any]], metric: str, c: str,
            scenario: str, seed: int) -> float:
    r = rows.get((c, scenario, seed))
    v = r.get(metric) if r is not None else None
    return float(v) if isinstance(v, int | float) and math.isfinite(float(v)) else math.nan


def index_spread(result: BenchResult) -> dict[str, dict[str, tuple[float, float, int]]]:
    """The spread of every road index over the road seeds: the index computed on each
    seed alone (its runs and the reference's on that road), lowest and highest.

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.

    Returns
    -------
    dict
        ``name -> {index key: (lowest, highest, seeds)}`` for the keys computed from road
        runs (not ``J_comfort``, ``J_road_holding``: sine roads, no seed); NaN and 0 seeds
        where no seed gives the index.
    """
    cfg = result.config
    ref = cfg.reference_name
    rows = _values(result)
    out: dict[str, dict[str, tuple[float, float, int]]] = {}
    for c in result.controller_names + cfg.sweep_names:
        out[c] = {}
        for key, (metric, relative, events) in _SEEDED_INDICES.items():
            scens = [s for s in cfg.scenarios if events is None or s.is_event == events]
            seeds = sorted({sd for s in scens for sd in s.seeds})
            per_seed = []
            for sd in seeds:
                vals = []
                for s in scens:
                    if sd not in s.seeds:
                        continue
                    x = _metric(rows, metric, c, s.name, sd)
                    r = _metric(rows, metric, ref, s.name, sd) if relative else 1.0
                    if math.isfinite(x) and r > 0:
                        vals.append(x / r)
                if vals:
                    per_seed.append(float(np.mean(vals)))
            out[c][key] = ((min(per_seed), max(per_seed), len(per_seed)) if per_seed
                           else (math.nan, math.nan, 0))
    return out


def report_roads(result: BenchResult) -> int:
    """Road seeds of the report's random-road scenarios (the agent rows' label).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.

    Returns
    -------
    int
        Distinct seeds of the random-road scenarios (of all scenarios when none is).
    """
    seeds = {sd for s in result.config.scenarios if not s.is_event for sd in s.seeds}
    return len(seeds or {sd for s in result.config.scenarios for sd in s.seeds})


def agent_label(result: BenchResult, name: str, roads: int | None = None) -> str:
    """A controller's row label: an agent's says it played the report's own roads
    (its claims are in the agent evaluation section on reserved test roads).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    name : str
        The controller.
    roads : int, optional
        Roads it played (default :func:`report_roads`).

    Returns
    -------
    str
        ``name`` for a law; ``"<name> (<n> report roads)"`` for an agent.
    """
    if name not in {a.name for a in result.config.agents}:
        return name
    n = report_roads(result) if roads is None else roads
    return f"{name} ({n} report road{'s' if n != 1 else ''})"


def _status_counts(result: BenchResult, name: str) -> str:
    bad = [r["status"] for r in result.rows if r["controller"] == name and r["status"] != "ok"]
    return "" if not bad else f"{len(bad)} not ok"


def index_table_rows(result: BenchResult, spread: bool = True
                     ) -> tuple[list[str], list[list[str]], list[list[bool]]]:
    """Heading, cells and best flags of the indices table (controllers, then reference).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    spread : bool
        Each road index followed by its range over the road seeds in parentheses
        (:func:`index_spread`: the index computed on each seed alone, lowest-highest),
        where more than one seed gives it and the two ends print differently.

    Returns
    -------
    head : list of str
        Column headings.
    body : list of list of str
        Formatted cells (:data:`INDEX_DECIMALS` decimals), one row per controller, then
        the reference (``-`` where not available).
    flags : list of list of bool
        True where a cell is the best of the controllers in its column (:func:`best_of`).
    """
    idx = result.indices()
    names = result.controller_names
    best = best_of(idx, names)
    spreads = index_spread(result) if spread else {}
    ref = result.config.reference_name
    head = ["controller", *(h for h, _ in INDEX_COLUMNS.values()), "runs"]
    body, flags = [], []

    def cell(n: str, k: str) -> str:
        text = _fmt(idx[n][k])
        lo, hi, n_seeds = spreads.get(n, {}).get(k, (math.nan, math.nan, 0))
        if text != "-" and n_seeds > 1 and n != ref and _fmt(lo) != _fmt(hi):
            text += f" ({_fmt(lo)}\u2013{_fmt(hi)})"
        return text

    for n in [*names, ref]:
        label = agent_label(result, n) if n != ref else f"{n} (reference)"
        body.append([label, *(cell(n, k) for k in INDEX_COLUMNS),
                     _status_counts(result, n) or "ok"])
        flags.append([False, *(n in best[k] for k in INDEX_COLUMNS), False])
    return head, body, flags


def summary_table(result: BenchResult) -> str:
    """Plain-text indices table for the terminal; ``*`` marks the best of each column.

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.

    Returns
    -------
    str
    """
    head, body, flags = index_table_rows(result, spread=False)
    cells = [[c + ("*" if f else "") for c, f in zip(row, fl, strict=True)]
             for row, fl in zip(body, flags, strict=True)]
    widths = [max(len(h), *(len(r[j]) for r in cells)) for j, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) if j == 0 else h.rjust(w)
                       for j, (h, w) in enumerate(zip(head, widths, strict=True)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                               for j, (c, w) in enumerate(zip(r, widths, strict=True))))
    cfg = result.config
    lines.append(f"indices: lower is better, passive {cfg.reference_current_a:.2f} A = 1; "
                 "* best of the controllers in the column")
    return "\n".join(lines)


def _count_text(values: Sequence[float]) -> str:
    """Counts per road: the integers (up to 5 roads) or the mean and range."""
    v = [int(round(x)) for x in values if math.isfinite(x)]
    if not v:
        return "-"
    if len(v) <= 5:
        return " / ".join(map(str, v))
    return f"{np.mean(v):.1f} ({min(v)}-{max(v)})"


def scenario_table(result: BenchResult, scenario: str,
                   metrics: Sequence[str] | None = None
                   ) -> tuple[list[str], list[list[str]], list[list[bool]]]:
    """Means over seeds of :data:`SCENARIO_COLUMNS` for one scenario (best flagged).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    scenario : str
        The scenario's name.
    metrics : sequence of str, optional
        The columns (keys of :data:`SCENARIO_COLUMNS`; a group of
        :data:`SCENARIO_GROUPS`); default all.  With ``awk_rms_m_s2`` the ISO 2631-1
        comfort label follows.

    Returns
    -------
    head : list of str
        Column headings.
    body : list of list of str
        Cells, one precision per quantity (:data:`SCENARIO_COLUMNS`); counts as integers
        per road (seed order), or their mean and range over more than 5 roads.  One row
        per controller, then the reference (``-`` where not available).
    flags : list of list of bool
        True where a cell is the best of the controllers in its column
        (:data:`LOWER_IS_BETTER` metrics, :func:`best_names` on the printed values).
    """
    metrics = list(SCENARIO_COLUMNS) if metrics is None else list(metrics)
    ref = result.config.reference_name
    names = result.controller_names + [ref]
    spec = next(s for s in result.config.scenarios if s.name == scenario)
    rows = _values(result)
    means = {n: {m: result.mean(m, n, scenario) for m in metrics} for n in names}
    best = {m: best_names({n: means[n][m] for n in result.controller_names},
                          SCENARIO_COLUMNS[m][2], SCENARIO_COLUMNS[m][1])
            if m in LOWER_IS_BETTER else set() for m in metrics}
    label_col = "awk_rms_m_s2" in metrics
    head = ["controller", *(SCENARIO_COLUMNS[m][0] for m in metrics)]
    head += ["ISO 2631-1 comfort"] if label_col else []
    body, flags = [], []
    for n in names:
        cells = []
        for m in metrics:
            _, scale, fmt = SCENARIO_COLUMNS[m]
            if fmt == "count":
                cells.append(_count_text([_metric(rows, m, n, scenario, sd)
                                          for sd in spec.seeds]))
            else:
                x = means[n][m]
                cells.append(format(scale * x, fmt) if math.isfinite(x) else "-")
        if label_col:
            a = means[n]["awk_rms_m_s2"]
            cells.append(" / ".join(comfort_label(a)) if math.isfinite(a) else "-")
        label = agent_label(result, n, len(spec.seeds)) if n != ref else f"{n} (reference)"
        body.append([label, *cells])
        flags.append([False, *(n in best[m] for m in metrics)] + [False] * label_col)
    return head, body, flags
