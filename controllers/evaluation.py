"""The evaluation protocol of an agent bundle: through the harness against passive and tuned
laws on reserved test roads (``ces-train evaluate`` and the agent section of ``ces-bench``).

It lives in :mod:`controllers` so that both commands use it (the report may not import
:mod:`training`); :mod:`training.evaluate` re-exports every name.

The agent plays through :func:`controllers.load_agent` (frozen normalisation, its own
control period held inside the scenario's) on held-out test roads; by default on the
issue's goal scenarios: the ``dynamic`` valve, 1 ms scenario period (the agent decides
every 5 ms and holds), 10 s with the first second discarded, ISO 8608 class C at 20 m/s
and class D at 15 m/s.  Beside it: passive softest, the best constant current (searched
on the same roads for Wk comfort, :func:`controllers.best_constant_current`), and the
tuned skyhook (oracle and production sensors), SH-ADD and clipped LQR.  The goal check:
Wk RMS at least 5 % below the best constant's with RMS tyre load at most 2 % above it,
on every scenario.  The report says what the agent trained on
(:func:`controllers.evaluation_text.trained_roads`: the env id's road, or its road
randomisation); :mod:`controllers.evaluation_text` prints the result.

:func:`scenario_for` turns an env id and its kwargs (a task preset) into a harness
:class:`controllers.Scenario`, optionally on another fidelity, road or period.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ces_env.common.validation import positive
from controllers import PassiveConstant, best_constant_current, default_laws, evaluate
from controllers.agent import load_agent, read_manifest
from controllers.harness import Scenario
from controllers.protocol import calibration_seeds, paired_ratio_ci, reserved_test_seeds

#: The goal scenarios of issue 10: (name, ISO 8608 class, speed [m/s]).
GOAL_ROADS = (("C-20mps", "C", 20.0), ("D-15mps", "D", 15.0))
#: Goal thresholds: comfort gain over the best constant, tyre-load increase allowed.
GOAL_COMFORT_GAIN = 0.05
GOAL_TYRE_LOAD_INCREASE = 0.02
#: The comfort gain's 95 % interval must start at least this far below the yardstick.
GOAL_COMFORT_LOWER_BOUND = 0.03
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
        e.g. ``ces_env/SemiActiveQuarterCar-Comfort-v1``.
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


#: Name of the best constant current searched on the calibration roads (then played on
#: the test roads): the yardstick one could deploy, reported beside ``best_constant``.
CALIBRATED_CONSTANT = "best_constant[calibrated]"
#: The law an agent is also judged against (issue 21): the tuned skyhook on the
#: production sensors.
REFERENCE_LAW = "skyhook[sensors]"


def _ok_rows(rows: Sequence[Mapping[str, Any]], scenario: str, controller: str
             ) -> dict[int, Mapping[str, Any]]:
    return {int(r["seed"]): r for r in rows if r["scenario"] == scenario
            and r["controller"] == controller and r["status"] == "ok"}


def paired_change(rows: Sequence[Mapping[str, Any]], scenario: str, controller: str,
                  reference: str, key: str) -> dict[str, Any]:
    """``controller``'s mean ``key`` relative to ``reference``'s on the roads both ran.

    Parameters
    ----------
    rows : sequence of mapping
        Harness rows (``scenario``, ``controller``, ``seed``, ``status``, metrics).
    scenario, controller, reference : str
        Which rows to pair (by road seed).
    key : str
        The metric (``awk_rms_m_s2``, ``tyre_load_rms_ratio``, ...).

    Returns
    -------
    dict
        ``change`` (``mean(x) / mean(y) - 1``), ``low`` and ``high`` (its 95 % paired
        bootstrap interval, :func:`controllers.protocol.paired_ratio_ci`), ``per_road_min``
        and ``per_road_max`` (the range of the per-road ratios minus one) and ``roads``
        (the number of pairs); NaN figures with fewer than two pairs.
    """
    a = _ok_rows(rows, scenario, controller)
    b = _ok_rows(rows, scenario, reference)
    common = sorted(set(a) & set(b))
    x = [float(a[k][key]) for k in common]
    y = [float(b[k][key]) for k in common]
    out = {"change": math.nan, "low": math.nan, "high": math.nan,
           "per_road_min": math.nan, "per_road_max": math.nan, "roads": len(common)}
    if len(common) >= 2:
        out["change"], out["low"], out["high"] = paired_ratio_ci(x, y)
        per = [u / v - 1.0 for u, v in zip(x, y, strict=True)]
        out["per_road_min"], out["per_road_max"] = min(per), max(per)
    return out


def goal_check(rows: Sequence[Mapping[str, Any]], scenario: str, agent: str,
               reference: str = "best_constant") -> dict[str, Any]:
    """The goal of issue 21 on one scenario, from paired comparisons.

    Met when the Wk RMS is at least :data:`GOAL_COMFORT_GAIN` below ``reference``'s with
    the 95 % interval's upper end of the change at most ``-GOAL_COMFORT_LOWER_BOUND``
    (the gain's lower bound at least 3 %), and the RMS tyre load at most
    :data:`GOAL_TYRE_LOAD_INCREASE` above it (point estimate).

    Parameters
    ----------
    rows : sequence of mapping
        Harness rows.
    scenario, agent : str
        The scenario and the agent's controller name.
    reference : str
        The yardstick (``best_constant`` or :data:`CALIBRATED_CONSTANT`).

    Returns
    -------
    dict
        ``comfort`` and ``tyre_load`` (:func:`paired_change`), ``comfort_gain`` (minus
        the comfort change), ``comfort_gain_low`` (the gain's lower bound),
        ``tyre_load_change``, ``met``.
    """
    c = paired_change(rows, scenario, agent, reference, "awk_rms_m_s2")
    t = paired_change(rows, scenario, agent, reference, "tyre_load_rms_ratio")
    gain, gain_low = -c["change"], -c["high"]
    met = bool(gain >= GOAL_COMFORT_GAIN and gain_low >= GOAL_COMFORT_LOWER_BOUND
               and t["change"] <= GOAL_TYRE_LOAD_INCREASE)
    return {"reference": reference, "comfort": c, "tyre_load": t, "comfort_gain": gain,
            "comfort_gain_low": gain_low, "tyre_load_change": t["change"], "met": met}


#: The ``progress`` of :func:`evaluate_baselines` and :func:`evaluate_bundle`: a bool or a
#: callable ``(done, total, row)`` (:func:`controllers.evaluate`).
Progress = bool | Callable[[int, int, dict], None]


def _search_done(progress: Progress, table: Any) -> None:
    """Tell a callable ``progress`` about the runs of a best-constant search (made
    without it), once the search has ended."""
    if callable(progress):
        rows = list(table.rows)
        for k, r in enumerate(rows):
            progress(k + 1, len(rows), r)


def evaluation_runs(scenarios: Sequence[Scenario], n_seeds: int, n_calibration: int,
                    compare: Sequence[str] = DEFAULT_COMPARE, n_agents: int = 1) -> int:
    """The number of runs :func:`evaluate_baselines` and ``n_agents`` calls of
    :func:`evaluate_bundle` with its result make (the length of a progress bar).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The scenarios (each one's best-constant search plays its valve's steady-map
        current grid, :func:`controllers.best_constant_current`).
    n_seeds, n_calibration : int
        Test and calibration roads per scenario.
    compare : sequence of str
        :data:`DEFAULT_COMPARE` names.
    n_agents : int
        Agents played on the same baselines.

    Returns
    -------
    int
    """
    from ces_env.physics.reduction import reduced_valve

    total = 0
    laws = len([n for n in compare if n != "best_constant"])
    for sc in scenarios:
        runs = (laws + n_agents) * n_seeds
        if "best_constant" in compare:
            cfg = sc.make_env().config
            n_cur = len(reduced_valve(cfg.valve, cfg.damper, cfg.map_cache_dir).currents_a)
            runs += n_cur * (n_seeds + n_calibration) + n_seeds * (1 + (n_calibration > 0))
        total += runs
    return total


def evaluate_baselines(scenarios: Sequence[Scenario], seeds: Sequence[int],
                       calibration: Sequence[int] | None = None,
                       compare: Sequence[str] = DEFAULT_COMPARE,
                       processes: int | None = None, progress: Progress = False,
                       run_timeout_s: float | None = None,
                       executor: Any = None) -> dict[str, Any]:
    """The comparison laws and the best constant currents on the test roads.

    Computed once and shared by every agent evaluated on the same scenarios and roads
    (:func:`evaluate_bundle`'s ``baselines``).

    Parameters
    ----------
    scenarios : sequence of Scenario
        The scenarios.
    seeds : sequence of int
        The test road seeds.
    calibration : sequence of int, optional
        Road seeds on which :data:`CALIBRATED_CONSTANT` is searched (default the first
        ``len(seeds)`` calibration seeds of :mod:`controllers.protocol`); empty: not run.
    compare : sequence of str
        :data:`DEFAULT_COMPARE` names (``best_constant``: searched on the test roads).
    processes : int, optional
        Worker processes of the harness (not beside ``executor``).
    progress : bool or callable
        True: a line per run (the harness's); a callable ``(done, total, row)``: called
        once per run, the runs of each best-constant search when the search ends.
    run_timeout_s : float, optional
        Wall-time limit of each run [s] (:func:`controllers.evaluate`; None: its
        default).
    executor : {"local", "ray"} or controllers.executors.Executor, optional
        Where the runs go (:func:`controllers.evaluate`); an Executor is used and left
        open.

    Returns
    -------
    dict
        ``rows`` (harness rows), ``failures``, ``best_constant_a`` and
        ``calibrated_constant_a`` (per scenario name), ``seeds``, ``calibration_seeds``
        and ``scenarios`` (names).
    """
    seeds = [int(s) for s in seeds]
    calibration = (calibration_seeds(len(seeds)) if calibration is None
                   else [int(s) for s in calibration])
    overlap = set(seeds) & set(calibration)
    if overlap:
        raise ValueError(f"calibration roads {sorted(overlap)} are also test roads")
    laws = compare_controllers(compare)
    rows: list[dict[str, Any]] = []
    failures: list[dict[str, Any]] = []
    best_a: dict[str, float] = {}
    calibrated_a: dict[str, float] = {}
    for sc in scenarios:
        ctrls = dict(laws)
        if "best_constant" in compare:
            best_a[sc.name], table = best_constant_current(
                sc, seeds, processes=processes, executor=executor,
                run_timeout_s=run_timeout_s)
            _search_done(progress, table)
            ctrls["best_constant"] = PassiveConstant(best_a[sc.name], name="best_constant")
            if calibration:
                calibrated_a[sc.name], table = best_constant_current(
                    sc, calibration, processes=processes, executor=executor,
                    run_timeout_s=run_timeout_s)
                _search_done(progress, table)
                ctrls[CALIBRATED_CONSTANT] = PassiveConstant(calibrated_a[sc.name],
                                                             name=CALIBRATED_CONSTANT)
        res = evaluate(ctrls, sc, seeds, processes=processes, executor=executor,
                       keep_series=False, progress=progress, run_timeout_s=run_timeout_s)
        rows += res.table.rows
        failures += [dataclasses.asdict(f) for f in res.failures]
    return {"rows": rows, "failures": failures, "best_constant_a": best_a,
            "calibrated_constant_a": calibrated_a, "seeds": seeds,
            "calibration_seeds": calibration, "scenarios": [s.name for s in scenarios]}


def evaluate_bundle(path: str | Path, scenarios: Sequence[Scenario] | None = None,
                    seeds: Sequence[int] | None = None,
                    compare: Sequence[str] = DEFAULT_COMPARE, which: str = "best",
                    processes: int | None = None, progress: Progress = False,
                    calibration: Sequence[int] | None = None,
                    baselines: Mapping[str, Any] | None = None,
                    run_timeout_s: float | None = None,
                    executor: Any = None) -> dict[str, Any]:
    """Evaluate a bundle through the harness beside the comparison laws.

    Parameters
    ----------
    path : str or Path
        The bundle.
    scenarios : sequence of Scenario, optional
        Default :func:`goal_scenarios` of the bundle's environment.
    seeds : sequence of int, optional
        Road seeds; default :data:`controllers.protocol.DEFAULT_TEST_ROADS` reserved test
        roads (:func:`controllers.protocol.reserved_test_seeds`).
    compare : sequence of str
        :data:`DEFAULT_COMPARE` names.
    which : {"best", "final"}
    processes : int, optional
        Worker processes of the harness, for the laws and the agent alike (2 or more:
        an agent that crashes, exits or hangs costs only its own runs; the workers
        rebuild it from ``path``, with one torch thread each); None or 1: in this
        process.
    progress : bool or callable
        True: a line per run (the harness's ``progress``); a callable ``(done, total,
        row)``: called once per run (:func:`evaluate_baselines`).
    calibration : sequence of int, optional
        Calibration roads of :data:`CALIBRATED_CONSTANT` (:func:`evaluate_baselines`).
    baselines : mapping, optional
        :func:`evaluate_baselines` of the same scenarios and seeds, to share between
        agents; default computed here.
    run_timeout_s : float, optional
        Wall-time limit of each run [s] (:func:`controllers.evaluate`): a run over it is
        a failed row ``TimeLimitExceeded``.  None: the harness's default on worker
        processes, none in this process; a number with ``processes`` None or 1: the runs
        go to one worker process.
    executor : {"local", "ray"} or controllers.executors.Executor, optional
        Where the runs go, instead of ``processes`` (:func:`controllers.evaluate`; the
        agent runs there too, rebuilt from ``path``); an Executor is used and left open.

    Returns
    -------
    dict
        ``rows`` (one per controller, scenario and seed: the harness table), ``means``
        (per scenario and controller: Wk RMS, tyre load, dynamic travel, return per
        second, runs), ``paired`` (per scenario and controller: :func:`paired_change` of
        Wk RMS and tyre load against ``best_constant``, and the agent's against
        :data:`CALIBRATED_CONSTANT` and :data:`REFERENCE_LAW`), ``best_constant_a`` and
        ``calibrated_constant_a`` per scenario, ``goal`` (per scenario
        :func:`goal_check` against ``best_constant``, ``calibrated`` the same against
        :data:`CALIBRATED_CONSTANT`, ``vs_skyhook`` the agent against
        :data:`REFERENCE_LAW`: Wk and tyre-load changes, ``matched`` when neither is
        above; ``met`` overall), ``agent`` and ``failures``.
    """
    if run_timeout_s is not None:  # refused before any run
        run_timeout_s = positive("run_timeout_s", run_timeout_s, "s")
    m = read_manifest(path)
    if scenarios is None:
        scenarios = goal_scenarios(m["env"]["id"], m["env"]["kwargs"])
    seeds = [int(s) for s in seeds] if seeds is not None else reserved_test_seeds()
    if baselines is None:
        baselines = evaluate_baselines(scenarios, seeds, calibration, compare,
                                       processes=processes, progress=progress,
                                       run_timeout_s=run_timeout_s, executor=executor)
    elif (list(baselines["seeds"]) != seeds
          or list(baselines["scenarios"]) != [s.name for s in scenarios]):
        raise ValueError("baselines were computed on other roads or scenarios")
    agent = load_agent(path, which=which)
    rows: list[dict[str, Any]] = list(baselines["rows"])
    failures = list(baselines["failures"])
    for sc in scenarios:
        res_a = evaluate({agent.name: agent}, sc, seeds, processes=processes,
                         executor=executor, keep_series=False, progress=progress,
                         run_timeout_s=run_timeout_s)
        rows += res_a.table.rows
        failures += [dataclasses.asdict(f) for f in res_a.failures]
    present = {r["controller"] for r in rows}
    names = [agent.name, *(n for n in (*compare, CALIBRATED_CONSTANT) if n in present)]
    means: dict[str, dict[str, dict[str, float]]] = {}
    paired: dict[str, dict[str, dict[str, Any]]] = {}
    for sc in scenarios:
        means[sc.name] = {}
        paired[sc.name] = {}
        for n in names:
            sel = list(_ok_rows(rows, sc.name, n).values())

            def mean(key, sel=sel):
                v = [float(r[key]) for r in sel if key in r]
                return sum(v) / len(v) if v else math.nan

            means[sc.name][n] = {"awk_rms_m_s2": mean("awk_rms_m_s2"),
                                 "tyre_load_rms_ratio": mean("tyre_load_rms_ratio"),
                                 "travel_dynamic_rms_m": mean("travel_dynamic_rms_m"),
                                 "return_per_s": mean("return") / sc.duration_s,
                                 "runs_ok": len(sel)}
            if "best_constant" in present and n != "best_constant":
                paired[sc.name][n] = {
                    key: paired_change(rows, sc.name, n, "best_constant", key)
                    for key in ("awk_rms_m_s2", "tyre_load_rms_ratio")}
    goal: dict[str, Any] = {}
    if "best_constant" in present:
        goal = {sc.name: goal_check(rows, sc.name, agent.name) for sc in scenarios}
        goal["met"] = all(goal[sc.name]["met"] for sc in scenarios)
        if CALIBRATED_CONSTANT in present:
            cal = {sc.name: goal_check(rows, sc.name, agent.name, CALIBRATED_CONSTANT)
                   for sc in scenarios}
            cal["met"] = all(cal[sc.name]["met"] for sc in scenarios)
            goal["calibrated"] = cal
    if REFERENCE_LAW in present:
        vs: dict[str, Any] = {}
        for sc in scenarios:
            c = paired_change(rows, sc.name, agent.name, REFERENCE_LAW, "awk_rms_m_s2")
            t = paired_change(rows, sc.name, agent.name, REFERENCE_LAW, "tyre_load_rms_ratio")
            vs[sc.name] = {"comfort": c, "tyre_load": t,
                           "matched": bool(c["change"] <= 0.0 and t["change"] <= 0.0)}
        vs["matched"] = all(vs[sc.name]["matched"] for sc in scenarios)
        goal["vs_skyhook"] = vs
    return {"bundle": str(path), "which": which, "seeds": seeds,
            "calibration_seeds": list(baselines["calibration_seeds"]),
            "agent": {"name": agent.name, "observes": agent.observes, "mode": agent.mode,
                      "algo": agent.algo, "control_period_s": agent.control_period_s,
                      "trained_on": _trained_roads(m)},
            "scenarios": [{"name": s.name, "fidelity": s.fidelity, "duration_s": s.duration_s,
                           "discard_s": s.discard_s, "road": dict(s.road),
                           "control_period_s": s.make_env().dt} for s in scenarios],
            "best_constant_a": dict(baselines["best_constant_a"]),
            "calibrated_constant_a": dict(baselines["calibrated_constant_a"]),
            "means": means, "paired": paired, "goal": goal, "rows": rows,
            "failures": failures}


def _trained_roads(manifest: Mapping[str, Any]) -> str:
    from controllers.evaluation_text import trained_roads

    return trained_roads(manifest)
