"""The evaluation of an agent bundle in words: what it trained on, and the plain-text table
of :func:`controllers.evaluation.evaluate_bundle`'s result that ``ces-train evaluate``
prints (and ``ces-bench``'s agent section shows), with the files it writes.

:mod:`training.evaluate` re-exports every name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ces_env.common.files import atomic_write_json, atomic_write_records_csv, atomic_write_text
from ces_env.common.provenance import jsonable
from controllers.evaluation import (
    GOAL_COMFORT_GAIN,
    GOAL_COMFORT_LOWER_BOUND,
    GOAL_TYRE_LOAD_INCREASE,
    REFERENCE_LAW,
)


def trained_roads(manifest: Mapping[str, Any]) -> str:
    """The roads a bundle trained on, in words.

    From its env record's road and road randomisation, e.g.
    ``"ISO 8608 class C at 20 m/s"`` or
    ``"ISO 8608 class B, C or D (equally likely) at 10-30 m/s (uniform), drawn per episode"``.

    Parameters
    ----------
    manifest : mapping
        A bundle manifest (:func:`controllers.agent.read_manifest`), read for its
        ``env`` record.

    Returns
    -------
    str
        The description.
    """
    env = manifest["env"]
    rr = env.get("road_randomization")
    if rr:
        cls = list(rr["classes"])
        cls_text = cls[0] if len(cls) == 1 else ", ".join(cls[:-1]) + f" or {cls[-1]} " \
            "(equally likely)"
        lo, hi = rr["speeds_m_s"]
        speed = f"{lo:g} m/s" if lo == hi else f"{lo:g}-{hi:g} m/s (uniform)"
        text = f"ISO 8608 class {cls_text} at {speed}, drawn per episode"
        rw = rr.get("reward")
        if rw:
            text += (", reward relative to each road's best constant (tyre price "
                     f"{rw['tyre_price']:g}" + (f", dual ascent at {rw['price_rate']:g} per "
                     f"validation to {rw['target_tyre_ratio']:g} x its tyre load"
                     if rw["price_rate"] > 0 else "") + ")")
        return text
    road = env.get("road") or {}
    if road.get("kind") == "iso8608":
        return f"ISO 8608 class {road.get('road_class')} at {road.get('speed_m_s'):g} m/s"
    return f"{road.get('kind', 'its env id')} road at {road.get('speed_m_s', math.nan):g} m/s"


def percent_text(x: float) -> str:
    """A relative change as a signed percentage with one decimal (``-0.051`` ->
    ``"-5.1"``; ``"nan"`` when not finite), as the evaluation tables print it.

    Parameters
    ----------
    x : float
        The change (``-0.05``: 5 % below).

    Returns
    -------
    str
    """
    return f"{100 * x:+.1f}" if math.isfinite(x) else "nan"


def interval_text(c: Mapping[str, Any]) -> str:
    """A :func:`~controllers.evaluation.paired_change` result as ``-5.1 % [-6.0, -4.2]``:
    the change and its 95 % interval, in percent with one decimal.

    Parameters
    ----------
    c : mapping
        ``change``, ``low``, ``high``.

    Returns
    -------
    str
    """
    return f"{percent_text(c['change'])} % [{percent_text(c['low'])}, {percent_text(c['high'])}]"


def format_evaluation(ev: Mapping[str, Any]) -> str:
    """A plain-text table of :func:`evaluate_bundle`'s means, intervals and goal check.

    Parameters
    ----------
    ev : mapping
        :func:`evaluate_bundle`'s result.

    Returns
    -------
    str
        Per scenario and controller: Wk RMS, tyre load, travel, return per second, and
        the paired change of Wk RMS and tyre load against the best constant with its 95 %
        interval; then the goal checks, the agent against the tuned skyhook, the roads
        and failed runs.
    """
    a = ev["agent"]
    seeds = list(ev["seeds"])
    cal = list(ev.get("calibration_seeds") or [])
    lines = [f"agent {a['name']} ({a['algo']}, decides every {a['control_period_s'] * 1e3:g} "
             f"ms, observes {a['observes']})",
             f"test roads: {len(seeds)} per scenario, seeds {seeds[0]}-{seeds[-1]}"
             if seeds == list(range(seeds[0], seeds[0] + len(seeds)))
             else f"test roads: {len(seeds)} per scenario, seeds {seeds}"]
    if cal:
        lines.append(f"calibration roads (best_constant[calibrated]): {len(cal)}, seeds "
                     f"{cal[0]}-{cal[-1]}")
    if a.get("trained_on"):
        lines.append(f"trained on {a['trained_on']}")
    lines.append("changes are paired (same roads) means, 95 % paired-bootstrap intervals "
                 "in brackets")
    for sc in ev["scenarios"]:
        name = sc["name"]
        bc = ev["best_constant_a"].get(name)
        cc = (ev.get("calibrated_constant_a") or {}).get(name)
        lines += ["", f"{name}: {sc['fidelity']}, {sc['control_period_s'] * 1e3:g} ms, "
                      f"{sc['duration_s']:g} s (first {sc['discard_s']:g} s discarded)"
                      + (f"; best constant {bc:.2f} A on these roads" if bc is not None
                         else "")
                      + (f", {cc:.2f} A on the calibration roads" if cc is not None else "")]
        lines.append(f"  {'controller':28s} {'a_wk [m/s^2]':>12s} {'F_dyn/F_st':>11s} "
                     f"{'travel [mm]':>11s} {'return/s':>9s}  {'Wk vs best const.':>24s}  "
                     f"{'tyre load vs best const.':>24s}")
        pair = (ev.get("paired") or {}).get(name, {})
        for n, v in ev["means"][name].items():
            p = pair.get(n)
            rel = (f"  {interval_text(p['awk_rms_m_s2']):>24s}  "
                   f"{interval_text(p['tyre_load_rms_ratio']):>24s}") if p else ""
            lines.append(f"  {n:28s} {v['awk_rms_m_s2']:12.4f} {v['tyre_load_rms_ratio']:11.4f} "
                         f"{1e3 * v['travel_dynamic_rms_m']:11.2f} {v['return_per_s']:9.3f}"
                         + rel)
    g = ev.get("goal") or {}
    need = (f"need gain >= {100 * GOAL_COMFORT_GAIN:g} % with its lower bound >= "
            f"{100 * GOAL_COMFORT_LOWER_BOUND:g} %, tyre load <= "
            f"{100 * GOAL_TYRE_LOAD_INCREASE:+g} %")
    for label, block in (("best constant on these roads", g),
                         ("best constant on the calibration roads", g.get("calibrated"))):
        if not block:
            continue
        lines += ["", f"goal against the {label} ({need}):"]
        for sc in ev["scenarios"]:
            x = block[sc["name"]]
            c = x["comfort"]
            lines.append(f"  {sc['name']}: Wk gain {percent_text(x['comfort_gain'])} % "
                         f"[{percent_text(-c['high'])}, {percent_text(-c['low'])}], per road "
                         f"{percent_text(-c['per_road_max'])} to "
                         f"{percent_text(-c['per_road_min'])} %; tyre "
                         f"load {interval_text(x['tyre_load'])}: "
                         f"{'met' if x['met'] else 'not met'} ({c['roads']} roads)")
        lines.append(f"  goal {'MET' if block['met'] else 'NOT MET'}")
    vs = g.get("vs_skyhook")
    if vs:
        lines += ["", f"agent against {REFERENCE_LAW} (match: Wk and tyre load not above):"]
        for sc in ev["scenarios"]:
            x = vs[sc["name"]]
            lines.append(f"  {sc['name']}: Wk {interval_text(x['comfort'])}, tyre load "
                         f"{interval_text(x['tyre_load'])}: "
                         f"{'matched' if x['matched'] else 'not matched'}")
    if ev["failures"]:
        lines.append(f"{len(ev['failures'])} run(s) failed: " + "; ".join(
            f"{f['controller']} | {f['scenario']} | seed {f['seed']}: {f['error']}"
            for f in ev["failures"][:5]))
    return "\n".join(lines)


def write_evaluation(ev: Mapping[str, Any], out: str | Path) -> None:
    """``evaluation.json``, ``metrics.csv`` (one row per run) and ``evaluation.txt`` in
    ``out``, each written atomically (:mod:`ces_env.common.files`).

    Parameters
    ----------
    ev : mapping
        :func:`evaluate_bundle`'s result.
    out : str or Path
        Output directory (created if missing; the files are replaced).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "evaluation.json", jsonable(dict(ev)), indent=1)
    atomic_write_records_csv(out / "metrics.csv", ev["rows"])
    atomic_write_text(out / "evaluation.txt", format_evaluation(ev) + "\n")
