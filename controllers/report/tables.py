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
from typing import TYPE_CHECKING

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
#: Columns of the per-scenario tables: metric -> heading (:func:`ces_env.metrics.ride_metrics`:
#: ``deflection_rms_m`` is measured from the static ride height and so is
#: ``sqrt(travel_dynamic_rms_m^2 + ride_height_change_m^2)``; ``ride_height_change_m`` is the
#: mean deflection, negative when packed down; ``travel_bump_usage`` the peak compression
#: over the bump clearance).
SCENARIO_METRICS: dict[str, str] = {
    "awk_rms_m_s2": "a_wk RMS [m/s^2]",
    "vdv_m_s175": "VDV [m/s^1.75]",
    "acc_peak_m_s2": "peak acc. [m/s^2]",
    "tyre_load_rms_ratio": "F_dyn/F_st RMS [-]",
    "tyre_share_below_10pct": "share F<0.1F_st [-]",
    "liftoff_events": "lift-offs",
    "deflection_rms_m": "defl. RMS [m]",
    "travel_dynamic_rms_m": "dyn. travel RMS [m]",
    "ride_height_change_m": "ride-height change [m]",
    "deflection_max_m": "defl. max [m]",
    "travel_bump_usage": "bump-travel usage [-]",
    "end_stop_hits": "end-stop hits",
    "current_rms_a": "i RMS [A]",
    "solenoid_power_mean_w": "P_sol [W]",
    "damper_power_mean_w": "P_damper [W]",
}
#: Scenario-table metrics whose best is the lowest (``ride_height_change_m`` is signed: not
#: ranked).
LOWER_IS_BETTER = ("awk_rms_m_s2", "vdv_m_s175", "acc_peak_m_s2", "tyre_load_rms_ratio",
                    "tyre_share_below_10pct", "deflection_rms_m", "travel_dynamic_rms_m",
                    "deflection_max_m", "travel_bump_usage")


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
    ride = [s.name for s in cfg.scenarios if not s.is_event]
    events = [s.name for s in cfg.scenarios if s.is_event]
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

    out = {}
    fref = result.frequency.get(ref)
    for c in names:
        d = {"comfort": rel("awk_rms_m_s2", c, ride),
             "road_holding": rel("tyre_load_rms_ratio", c, ride),
             "travel": rel("travel_dynamic_rms_m", c, ride),
             "event_vdv": rel("vdv_m_s175", c, events),
             "J_comfort": math.nan, "J_road_holding": math.nan,
             "awk_rms_m_s2": absmean("awk_rms_m_s2", c, ride),
             "current_rms_a": absmean("current_rms_a", c, [s.name for s in cfg.scenarios])}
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
    """Per index column, the controller(s) with the lowest finite value.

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
        Index key of :data:`INDEX_COLUMNS` -> the best names (ties within 1e-9
        relative); empty where none is finite.
    """
    best: dict[str, set[str]] = {}
    for key in INDEX_COLUMNS:
        if key == "current_rms_a":
            best[key] = set()
            continue
        vals = {n: indices[n][key] for n in names if math.isfinite(indices[n][key])}
        if not vals:
            best[key] = set()
            continue
        m = min(vals.values())
        best[key] = {n for n, v in vals.items() if v <= m * (1 + 1e-9) + 1e-15}
    return best


_COUNTS = ("liftoff_events", "end_stop_hits")


def _fmt(x: float, digits: int = 3) -> str:
    if not isinstance(x, int | float) or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}" if abs(x) >= 10 ** (-digits + 1) or x == 0 else f"{x:.3g}"


def _status_counts(result: BenchResult, name: str) -> str:
    bad = [r["status"] for r in result.rows if r["controller"] == name and r["status"] != "ok"]
    return "" if not bad else f"{len(bad)} not ok"


def index_table_rows(result: BenchResult) -> tuple[list[str], list[list[str]], list[list[bool]]]:
    """Heading, cells and best flags of the indices table (controllers, then reference).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.

    Returns
    -------
    head : list of str
        Column headings.
    body : list of list of str
        Formatted cells, one row per controller, then the reference (``-`` where not
        available).
    flags : list of list of bool
        True where a cell is the best of the controllers in its column.
    """
    idx = result.indices()
    names = result.controller_names
    best = best_of(idx, names)
    ref = result.config.reference_name
    head = ["controller", *(h for h, _ in INDEX_COLUMNS.values()), "runs"]
    body, flags = [], []
    for n in [*names, ref]:
        label = n if n != ref else f"{n} (reference)"
        body.append([label, *(_fmt(idx[n][k]) for k in INDEX_COLUMNS),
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
    head, body, flags = index_table_rows(result)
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


def scenario_table(result: BenchResult, scenario: str) -> tuple[list[str], list[list[str]],
                                                                 list[list[bool]]]:
    """Means over seeds of :data:`SCENARIO_METRICS` for one scenario (best flagged).

    Parameters
    ----------
    result : BenchResult
        The benchmark's result.
    scenario : str
        The scenario's name.

    Returns
    -------
    head : list of str
        Column headings.
    body : list of list of str
        Formatted cells, one row per controller, then the reference (``-`` where not available).
    flags : list of list of bool
        True where a cell is the best of the controllers in its column.
    """
    names = result.controller_names + [result.config.reference_name]
    means = {n: {m: result.mean(m, n, scenario) for m in SCENARIO_METRICS} for n in names}
    best = {}
    for m in SCENARIO_METRICS:
        vals = [means[n][m] for n in result.controller_names if math.isfinite(means[n][m])]
        best[m] = min(vals) if (vals and m in LOWER_IS_BETTER) else None
    head = ["controller", *SCENARIO_METRICS.values(), "ISO 2631-1 comfort"]
    body, flags = [], []
    for n in names:
        a = means[n]["awk_rms_m_s2"]
        label = " / ".join(comfort_label(a)) if math.isfinite(a) else "-"
        body.append([n, *(f"{means[n][m]:.3g}" if m in _COUNTS and math.isfinite(means[n][m])
                          else _fmt(means[n][m]) for m in SCENARIO_METRICS), label])
        flags.append([False, *(n in result.controller_names and best[m] is not None
                               and means[n][m] <= best[m] * (1 + 1e-9)
                               for m in SCENARIO_METRICS), False])
    return head, body, flags
