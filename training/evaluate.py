"""``ces-train evaluate``: a bundle through the harness against passive and tuned laws.

The agent plays through :func:`controllers.load_agent` (frozen normalisation, its own
control period held inside the scenario's) on held-out test roads; by default on the
issue's goal scenarios: the ``dynamic`` valve, 1 ms scenario period (the agent decides
every 5 ms and holds), 10 s with the first second discarded, ISO 8608 class C at 20 m/s
and class D at 15 m/s.  Beside it: passive softest, the best constant current (searched
on the same roads for Wk comfort, :func:`controllers.best_constant_current`), and the
tuned skyhook (oracle and production sensors), SH-ADD and clipped LQR.  The goal check:
Wk RMS at least 5 % below the best constant's with RMS tyre load at most 2 % above it,
on every scenario.  The report says what the agent trained on (:func:`trained_roads`:
the env id's road, or its road randomisation).

:func:`scenario_for` turns an env id and its kwargs (a task preset) into a harness
:class:`controllers.Scenario`, optionally on another fidelity, road or period.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ces_env.common.files import atomic_write_json, atomic_write_records_csv, atomic_write_text
from ces_env.common.provenance import jsonable
from controllers import PassiveConstant, best_constant_current, default_laws, evaluate
from controllers.agent import load_agent, read_manifest
from controllers.harness import Scenario
from training.protocol import held_out_seeds

#: The goal scenarios of issue 10: (name, ISO 8608 class, speed [m/s]).
GOAL_ROADS = (("C-20mps", "C", 20.0), ("D-15mps", "D", 15.0))
#: Goal thresholds: comfort gain over the best constant, tyre-load increase allowed.
GOAL_COMFORT_GAIN = 0.05
GOAL_TYRE_LOAD_INCREASE = 0.02
#: Comparison controllers of ``ces-train evaluate`` (names of :func:`compare_controllers`).
DEFAULT_COMPARE = ("passive_softest", "best_constant", "skyhook", "skyhook[sensors]",
                   "sh_add", "lqr")
#: EnvConfig fields a scenario sets through its own arguments.
_SCENARIO_FIELDS = ("fidelity", "episode_duration_s", "road", "action_mode")


def env_config(env_id: str, env_kwargs: Mapping[str, Any] | None = None):
    """The :class:`ces_env.env.config.EnvConfig` that ``gym.make(env_id, **env_kwargs)`` builds.

    Parameters
    ----------
    env_id : str
        A registered ces_env id.
    env_kwargs : mapping, optional
        Its arguments (copied).

    Returns
    -------
    ces_env.env.config.EnvConfig
        The built environment's ``config`` (the environment is closed).
    """
    import gymnasium as gym

    env = gym.make(env_id, **copy.deepcopy(dict(env_kwargs or {})))
    cfg = env.unwrapped.config
    env.close()
    return cfg


def scenario_for(env_id: str, env_kwargs: Mapping[str, Any] | None = None, *,
                 name: str | None = None, fidelity: str | None = None,
                 duration_s: float | None = None, road: Mapping[str, Any] | None = None,
                 control_period_s: float | None = None, discard_s: float = 0.0) -> Scenario:
    """A harness scenario of an environment id (with its kwargs), changes applied.

    Parameters
    ----------
    env_id : str
        e.g. ``ces_env/SemiActiveQuarterCar-Comfort-v0``.
    env_kwargs : mapping, optional
        The id's overrides (a bundle's ``env.kwargs``).
    name : str, optional
        Scenario label; default the id's name.
    fidelity : {"dynamic", "map", "linear"}, optional
        Replaces the id's valve fidelity.
    duration_s : float, optional
        Replaces the id's episode duration [s].
    control_period_s : float, optional
        Replaces the id's control period [s].
    road : mapping, optional
        :class:`ces_env.env.config.RoadConfig` fields merged into the id's road.
    discard_s : float
        Start of each record left out of the ride metrics [s].

    Returns
    -------
    controllers.Scenario
        The scenario (``action_mode="amperes"``, the harness's).

    Raises
    ------
    RuntimeError
        Without changes, the scenario's configuration differs from the id's.

    Notes
    -----
    Without changes the scenario's environment has the id's configuration exactly
    (checked), except ``action_mode="amperes"`` (the harness's).
    """
    kw = dict(copy.deepcopy(dict(env_kwargs or {})))
    cfg = env_config(env_id, kw)
    r = dataclasses.asdict(cfg.road)
    r.update(dict(road or {}))
    extra = {k: v for k, v in kw.items() if k not in _SCENARIO_FIELDS}
    extra.update(control_period_s=float(control_period_s or cfg.control_period_s),
                 physics_substep_s=cfg.physics_substep_s,
                 reward=dataclasses.asdict(cfg.reward),
                 sensors=dataclasses.asdict(cfg.sensors),
                 initial_current_a=cfg.initial_current_a)
    if not isinstance(cfg.car, str):
        extra["car"] = cfg.car
    sc = Scenario(name=name or env_id.split("/")[-1], fidelity=fidelity or cfg.fidelity,
                  duration_s=float(duration_s or cfg.episode_duration_s), road=r,
                  env_kwargs=extra, discard_s=discard_s)
    if fidelity is None and duration_s is None and road is None and control_period_s is None:
        got = sc.make_env().config
        want = cfg.replace(action_mode="amperes")
        if got != want:
            raise RuntimeError(f"scenario_for({env_id!r}): the scenario's configuration "
                               "differs from the id's (a field is not carried over)")
    return sc


def goal_scenarios(env_id: str, env_kwargs: Mapping[str, Any] | None = None,
                   fidelity: str = "dynamic", duration_s: float = 10.0,
                   control_period_s: float = 1e-3, discard_s: float = 1.0,
                   roads: Sequence[tuple[str, str, float]] = GOAL_ROADS) -> list[Scenario]:
    """The goal's scenarios with the agent's environment (sensors, reward, car).

    Parameters
    ----------
    env_id, env_kwargs
        The agent's environment (:func:`scenario_for`; a bundle's ``env`` record).
    fidelity : {"dynamic", "map", "linear"}
        Valve fidelity of the scenarios.
    duration_s : float
        Record length [s].
    control_period_s : float
        Scenario control period [s] (the agent's must be a multiple of it).
    discard_s : float
        Start of each record left out of the ride metrics [s].
    roads : sequence of (name, class, speed)
        ISO 8608 roads: scenario name, class, speed [m/s] (default
        :data:`GOAL_ROADS`).

    Returns
    -------
    list of controllers.Scenario
        One per road.
    """
    return [scenario_for(env_id, env_kwargs, name=n, fidelity=fidelity,
                         duration_s=duration_s, control_period_s=control_period_s,
                         discard_s=discard_s,
                         road={"kind": "iso8608", "road_class": c, "speed_m_s": v})
            for n, c, v in roads]


def compare_controllers(names: Sequence[str]) -> dict[str, Any]:
    """Law instances by name (``best_constant`` excluded: it is searched per scenario).

    Names: ``passive_softest``, ``passive_hardest`` and the tuned laws of
    :func:`controllers.default_laws` (``skyhook``, ``sh_add``, ``lqr``, ...), with a
    ``[sensors]`` suffix for the production-sensor (Kalman filter) version.

    Parameters
    ----------
    names : sequence of str
        Controller names (``best_constant`` is skipped).

    Returns
    -------
    dict
        Name -> controller instance.

    Raises
    ------
    ValueError
        An unknown name.
    """
    oracle = {c.name: c for c in default_laws("oracle")}
    sensors = {c.name: c for c in default_laws("sensors")}
    out = {}
    for n in names:
        if n == "best_constant":
            continue
        pool = sensors if n.endswith("[sensors]") else oracle
        if n not in pool:
            raise ValueError(f"unknown comparison controller {n!r}; known: "
                             f"{sorted(oracle) + sorted(sensors) + ['best_constant']}")
        out[n] = pool[n]
    return out


def evaluate_bundle(path: str | Path, scenarios: Sequence[Scenario] | None = None,
                    seeds: Sequence[int] | None = None,
                    compare: Sequence[str] = DEFAULT_COMPARE, which: str = "best",
                    processes: int | None = None, progress: bool = False) -> dict[str, Any]:
    """Evaluate a bundle through the harness beside the comparison laws.

    Parameters
    ----------
    path : str or Path
        The bundle.
    scenarios : sequence of Scenario, optional
        Default :func:`goal_scenarios` of the bundle's environment.
    seeds : sequence of int, optional
        Road seeds; default the first 5 test seeds (:mod:`training.protocol`).
    compare : sequence of str
        :data:`DEFAULT_COMPARE` names.
    which : {"best", "final"}
    processes : int, optional
        Worker processes for the laws (the agent runs in this process).
    progress : bool
        A line per run (the harness's ``progress``).

    Returns
    -------
    dict
        ``rows`` (one per controller, scenario and seed: the harness table), ``means``
        (per scenario and controller: Wk RMS, tyre load, dynamic travel, return per
        second), ``best_constant_a`` per scenario, ``goal`` (per scenario: comfort gain
        and tyre-load change against the best constant, met or not; ``met`` overall),
        ``agent`` (name, observes, control period) and ``failures``.
    """
    m = read_manifest(path)
    if scenarios is None:
        scenarios = goal_scenarios(m["env"]["id"], m["env"]["kwargs"])
    seeds = list(seeds) if seeds is not None else held_out_seeds(5)
    agent = load_agent(path, which=which)
    laws = compare_controllers(compare)
    rows: list[dict[str, Any]] = []
    failures = []
    best_a: dict[str, float] = {}
    for sc in scenarios:
        ctrls = dict(laws)
        if "best_constant" in compare:
            best_a[sc.name], _ = best_constant_current(sc, seeds, processes=processes)
            ctrls["best_constant"] = PassiveConstant(best_a[sc.name], name="best_constant")
        res = evaluate(ctrls, sc, seeds, processes=processes, keep_series=False,
                       progress=progress)
        res_a = evaluate({agent.name: agent}, sc, seeds, keep_series=False, progress=progress)
        rows += res.table.rows + res_a.table.rows
        failures += [dataclasses.asdict(f) for f in res.failures + res_a.failures]
    names = [agent.name, *(n for n in compare if n in {r["controller"] for r in rows})]
    means: dict[str, dict[str, dict[str, float]]] = {}
    for sc in scenarios:
        means[sc.name] = {}
        for n in names:
            sel = [r for r in rows if r["scenario"] == sc.name and r["controller"] == n
                   and r["status"] == "ok"]

            def mean(key, sel=sel):
                v = [float(r[key]) for r in sel if key in r]
                return sum(v) / len(v) if v else math.nan

            means[sc.name][n] = {"awk_rms_m_s2": mean("awk_rms_m_s2"),
                                 "tyre_load_rms_ratio": mean("tyre_load_rms_ratio"),
                                 "travel_dynamic_rms_m": mean("travel_dynamic_rms_m"),
                                 "return_per_s": mean("return") / sc.duration_s,
                                 "runs_ok": len(sel)}
    goal: dict[str, Any] = {}
    if "best_constant" in compare:
        met = True
        for sc in scenarios:
            a, b = means[sc.name][agent.name], means[sc.name]["best_constant"]
            gain = 1.0 - a["awk_rms_m_s2"] / b["awk_rms_m_s2"]
            tyre = a["tyre_load_rms_ratio"] / b["tyre_load_rms_ratio"] - 1.0
            ok = bool(gain >= GOAL_COMFORT_GAIN and tyre <= GOAL_TYRE_LOAD_INCREASE)
            met = met and ok
            goal[sc.name] = {"comfort_gain": gain, "tyre_load_change": tyre, "met": ok}
        goal["met"] = met
    return {"bundle": str(path), "which": which, "seeds": seeds,
            "agent": {"name": agent.name, "observes": agent.observes, "mode": agent.mode,
                      "algo": agent.algo, "control_period_s": agent.control_period_s,
                      "trained_on": trained_roads(m)},
            "scenarios": [{"name": s.name, "fidelity": s.fidelity, "duration_s": s.duration_s,
                           "discard_s": s.discard_s, "road": dict(s.road),
                           "control_period_s": s.make_env().dt} for s in scenarios],
            "best_constant_a": best_a, "means": means, "goal": goal, "rows": rows,
            "failures": failures}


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


def format_evaluation(ev: Mapping[str, Any]) -> str:
    """A plain-text table of :func:`evaluate_bundle`'s means and the goal check.

    Parameters
    ----------
    ev : mapping
        :func:`evaluate_bundle`'s result.

    Returns
    -------
    str
        The table: per scenario and controller Wk RMS, tyre load, travel, return per
        second and change against the best constant; then the goal and failed runs.
    """
    a = ev["agent"]
    lines = [f"agent {a['name']} ({a['algo']}, decides every {a['control_period_s'] * 1e3:g} "
             f"ms, observes {a['observes']}); road seeds {ev['seeds']}"]
    if a.get("trained_on"):
        lines.append(f"trained on {a['trained_on']}")
    for sc in ev["scenarios"]:
        name = sc["name"]
        bc = ev["best_constant_a"].get(name)
        lines += ["", f"{name}: {sc['fidelity']}, {sc['control_period_s'] * 1e3:g} ms, "
                      f"{sc['duration_s']:g} s (first {sc['discard_s']:g} s discarded)"
                      + (f"; best constant {bc:.2f} A" if bc is not None else "")]
        head = f"  {'controller':28s} {'a_wk [m/s^2]':>12s} {'F_dyn/F_st':>11s} " \
               f"{'travel [mm]':>11s} {'return/s':>9s} {'vs best const.':>15s}"
        lines.append(head)
        ref = ev["means"][name].get("best_constant")
        for n, v in ev["means"][name].items():
            rel = ""
            if ref is not None and ref["awk_rms_m_s2"] > 0:
                rel = (f"{100 * (v['awk_rms_m_s2'] / ref['awk_rms_m_s2'] - 1):+.1f}% / "
                       f"{100 * (v['tyre_load_rms_ratio'] / ref['tyre_load_rms_ratio'] - 1):+.1f}%")
            lines.append(f"  {n:28s} {v['awk_rms_m_s2']:12.4f} {v['tyre_load_rms_ratio']:11.4f} "
                         f"{1e3 * v['travel_dynamic_rms_m']:11.2f} {v['return_per_s']:9.3f} "
                         f"{rel:>15s}")
    g = ev.get("goal") or {}
    if g:
        lines.append("")
        for sc in ev["scenarios"]:
            x = g[sc["name"]]
            lines.append(f"goal on {sc['name']}: comfort {100 * x['comfort_gain']:+.1f} % "
                         f"(need >= {100 * GOAL_COMFORT_GAIN:g}), tyre load "
                         f"{100 * x['tyre_load_change']:+.1f} % (need <= "
                         f"{100 * GOAL_TYRE_LOAD_INCREASE:g}): "
                         f"{'met' if x['met'] else 'not met'}")
        lines.append(f"goal {'MET' if g['met'] else 'NOT MET'} (vs best constant current; "
                     "'vs best const.' columns: Wk RMS / tyre load change)")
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
