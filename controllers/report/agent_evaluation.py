"""The agent evaluation section of the ``ces-bench`` report (issue 21): every agent bundle
on reserved test roads, paired against the best constant current and the tuned
``skyhook[sensors]``, by the protocol of ``ces-train evaluate``.

:class:`AgentEvaluationSpec` is the ``agent_evaluation`` section of the scenario file;
:func:`run_agent_evaluation` plays it with :func:`controllers.evaluation.evaluate_bundle`
(the laws and the constants computed once per set of scenarios and shared by the agents
that have them); :func:`evaluation_tables` gives the cells the report prints.  The roads,
intervals and yardsticks are those of :mod:`controllers.protocol` and
:mod:`controllers.evaluation` (nothing is re-implemented here).  May import
:mod:`controllers`, :mod:`ces_env` and :mod:`controllers.report.config_fields`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from ces_env.common.provenance import jsonable
from ces_env.common.validation import (
    Bool,
    Choice,
    Int,
    Real,
    ValidationError,
    check_fields,
)
from ces_env.physics.damper import FIDELITIES
from controllers.evaluation import GOAL_ROADS, REFERENCE_LAW
from controllers.protocol import DEFAULT_TEST_ROADS, SEED_RANGE_SIZE

#: Fewest reserved test roads per scenario whose figures are a claim (the protocol's
#: default, :data:`controllers.protocol.DEFAULT_TEST_ROADS`); fewer are allowed for quick
#: looks, and the report says they are no claim.
CLAIM_TEST_ROADS = DEFAULT_TEST_ROADS
#: Comparison laws of the report's agent evaluation (names of
#: :func:`controllers.evaluation.compare_controllers`); the two yardsticks,
#: ``best_constant`` and :data:`controllers.evaluation.REFERENCE_LAW`, must be among them.
AGENT_EVALUATION_COMPARE = ("passive_softest", "best_constant", REFERENCE_LAW)


def _parse_road(where: str, item: Any) -> tuple[str, str, float]:
    """``"C@20"`` -> ``("C-20mps", "C", 20.0)`` (ISO 8608 class at a speed [m/s])."""
    from ces_env.roads.iso8608 import ISO8608_CLASSES

    cls, _, speed = str(item).partition("@") if isinstance(item, str) else ("", "", "")
    try:
        v = float(speed)
    except ValueError:
        v = math.nan
    if cls not in ISO8608_CLASSES or not 0.5 <= v <= 60.0:
        raise ValidationError(where, item, "is not CLASS@SPEED", message=(
            f"{where} = {item!r}: must be CLASS@SPEED, an ISO 8608 class in "
            f"{list(ISO8608_CLASSES)} and a speed in [0.5, 60] m/s, e.g. 'C@20'"))
    return f"{cls}-{v:g}mps", cls, v


@dataclass(frozen=True)
class AgentEvaluationSpec:
    """The ``agent_evaluation`` section: how each agent bundle is evaluated on reserved
    test roads (:mod:`controllers.protocol`), as ``ces-train evaluate`` does it.

    Every agent bundle of the report plays ``test_roads`` reserved test roads (seeds
    40 000 on, which no training, validation, gain tuning or yardstick calibration uses)
    per scenario, beside the ``compare`` laws on the same roads; the best constant
    current is searched on those roads and on ``calibration_roads`` calibration roads
    (30 000 on), both reported; every change is paired, with a 95 % BCa interval
    (:func:`controllers.protocol.paired_ratio_ci`).  The scenarios are the goal's
    (:func:`controllers.evaluation.goal_scenarios`) with the agent's own sensors, car and
    reward.  Fewer than :data:`CLAIM_TEST_ROADS` roads are allowed (a quick look) and the
    report says their figures are no claim.

    Attributes
    ----------
    enabled : bool
        Evaluate the agents (only agent bundles are: a bare ``.zip`` has no known
        normalisation or control period, which the report says).
    test_roads : int
        Reserved test roads per scenario, in [1, :data:`controllers.protocol.SEED_RANGE_SIZE`].
    calibration_roads : int or None
        Calibration roads of ``best_constant[calibrated]``; None: as many as
        ``test_roads``.
    roads : tuple of str
        ISO 8608 roads as ``CLASS@SPEED`` [m/s] (default the goal's, C@20 and D@15).
    fidelity : str
        Valve fidelity of the scenarios.
    duration_s, discard_s : float
        Record length and the start left out of the metrics [s].
    control_period_s : float
        Scenario control period [s] (the agent's must be a multiple of it).
    compare : tuple of str
        Comparison laws; ``best_constant`` and ``skyhook[sensors]`` must be among them.
    """

    enabled: bool = True
    test_roads: int = DEFAULT_TEST_ROADS
    calibration_roads: int | None = None
    roads: tuple[str, ...] = tuple(f"{c}@{v:g}" for _, c, v in GOAL_ROADS)
    fidelity: str = "dynamic"
    duration_s: float = 10.0
    discard_s: float = 1.0
    control_period_s: float = 1e-3
    compare: tuple[str, ...] = AGENT_EVALUATION_COMPARE

    FIELDS: ClassVar[dict[str, Any]] = {
        "enabled": Bool(), "test_roads": Int(1, SEED_RANGE_SIZE),
        "fidelity": Choice(FIDELITIES), "duration_s": Real(0.0, 3600.0, lo_open=True),
        "discard_s": Real(0.0, 3600.0), "control_period_s": Real(1e-4, 1.0),
    }

    def __post_init__(self) -> None:
        check_fields(self, self.FIELDS)
        name = type(self).__name__
        cal = self.test_roads if self.calibration_roads is None else self.calibration_roads
        object.__setattr__(self, "calibration_roads",
                           Int(1, SEED_RANGE_SIZE).check(f"{name}.calibration_roads", cal))
        if self.duration_s < self.discard_s + 1.0:
            raise ValidationError(f"{name}.duration_s", self.duration_s, "is too short",
                                  message=f"{name}.duration_s = {self.duration_s:g} s must "
                                  f"be at least discard_s + 1 s = {self.discard_s + 1.0:g} s")
        roads = self.roads
        if isinstance(roads, str) or not isinstance(roads, list | tuple) or not roads:
            raise ValidationError(f"{name}.roads", roads, "is not a list", message=(
                f"{name}.roads = {roads!r}: must be a non-empty list of CLASS@SPEED, e.g. "
                "['C@20', 'D@15']"))
        parsed = [_parse_road(f"{name}.roads[{k}]", r) for k, r in enumerate(roads)]
        for (_, _, v), r in zip(parsed, roads, strict=True):
            if v * self.duration_s < 45.5:
                raise ValidationError(f"{name}.roads", r, "is too short", message=(
                    f"{name}: an ISO 8608 road needs speed x duration_s >= 45.5 m (the "
                    f"longest ISO wavelength), got {r} x {self.duration_s:g} s = "
                    f"{v * self.duration_s:g} m"))
        object.__setattr__(self, "roads", tuple(f"{c}@{v:g}" for _, c, v in parsed))
        comp = self.compare
        if isinstance(comp, str) or not isinstance(comp, list | tuple) or not all(
                isinstance(c, str) for c in comp):
            raise ValidationError(f"{name}.compare", comp, "is not a list of names")
        missing = [n for n in ("best_constant", REFERENCE_LAW) if n not in comp]
        if missing:
            raise ValidationError(f"{name}.compare", list(comp), "lacks a yardstick", message=(
                f"{name}.compare = {list(comp)} lacks {missing}: the agent is judged against "
                f"the best constant current and {REFERENCE_LAW}"))
        from controllers.evaluation import compare_controllers

        try:
            compare_controllers(comp)
        except ValueError as exc:
            raise ValidationError(f"{name}.compare", list(comp), "unknown", message=(
                f"{name}.compare: {exc}")) from None
        object.__setattr__(self, "compare", tuple(dict.fromkeys(comp)))

    @property
    def goal_roads(self) -> tuple[tuple[str, str, float], ...]:
        """The roads as (scenario name, ISO 8608 class, speed [m/s])
        (:func:`controllers.evaluation.goal_scenarios`)."""
        return tuple(_parse_road("roads", r) for r in self.roads)

    @property
    def is_claim(self) -> bool:
        """At least :data:`CLAIM_TEST_ROADS` test roads per scenario."""
        return self.test_roads >= CLAIM_TEST_ROADS


# =======================================================================================
# Running the section
# =======================================================================================
def run_agent_evaluation(spec: AgentEvaluationSpec, agents: Sequence[Any], *,
                         executor: Any = None, progress: Callable[..., None] | None = None,
                         run_timeout_s: float | None = None) -> dict[str, Any]:
    """Evaluate every agent bundle on the reserved test roads (:class:`AgentEvaluationSpec`).

    Parameters
    ----------
    spec : AgentEvaluationSpec
        The section.
    agents : sequence of controllers.report.AgentSpec
        The report's agents (``path``, ``name``); a bare ``.zip`` is skipped, with the
        reason recorded.
    executor : controllers.executors.Executor, optional
        Where the runs go (the report's); None: this process.
    progress : callable, optional
        ``(done, total, row)`` once per run (:func:`controllers.evaluation.evaluate_bundle`).
    run_timeout_s : float, optional
        Wall-time limit of each run [s].

    Returns
    -------
    dict
        ``test_roads``, ``calibration_roads``, ``seeds``, ``calibration_seeds``, ``claim``
        (at least :data:`CLAIM_TEST_ROADS` roads), ``compare``, ``agents`` (report label ->
        :func:`controllers.evaluation.evaluate_bundle`'s result plus ``label`` and
        ``path``, or ``{"label", "path", "skipped": reason}`` or ``{..., "error": text}``),
        ``failures`` (failed runs and agents that could not be evaluated) and ``wall_s``.
    """
    from controllers.agent import is_bundle, read_manifest
    from controllers.evaluation import evaluate_baselines, evaluate_bundle, goal_scenarios
    from controllers.protocol import calibration_seeds, reserved_test_seeds

    t0 = time.perf_counter()
    seeds = reserved_test_seeds(spec.test_roads)
    cal = calibration_seeds(spec.calibration_roads)
    out: dict[str, Any] = {
        "test_roads": spec.test_roads, "calibration_roads": spec.calibration_roads,
        "seeds": seeds, "calibration_seeds": cal, "claim": spec.is_claim,
        "claim_test_roads": CLAIM_TEST_ROADS, "compare": list(spec.compare), "agents": {},
        "failures": []}
    shared: dict[str, dict[str, Any]] = {}
    for a in agents if spec.enabled else ():
        entry: dict[str, Any] = {"label": a.name, "path": str(a.path)}
        if not is_bundle(a.path):
            entry["skipped"] = (f"{a.path} is not a ces-train bundle: its observation "
                                "normalisation and control period are unknown, so it is not "
                                "evaluated on the reserved roads")
            out["agents"][a.name] = entry
            continue
        try:
            m = read_manifest(a.path)
            scen = goal_scenarios(m["env"]["id"], m["env"]["kwargs"], fidelity=spec.fidelity,
                                  duration_s=spec.duration_s,
                                  control_period_s=spec.control_period_s,
                                  discard_s=spec.discard_s, roads=spec.goal_roads)
            key = json.dumps(jsonable([dataclasses.asdict(s) for s in scen]), sort_keys=True)
            if key not in shared:
                shared[key] = evaluate_baselines(scen, seeds, cal, spec.compare,
                                                 progress=progress or False,
                                                 run_timeout_s=run_timeout_s,
                                                 executor=executor)
            ev = evaluate_bundle(a.path, scen, seeds, compare=spec.compare, calibration=cal,
                                 baselines=shared[key], progress=progress or False,
                                 run_timeout_s=run_timeout_s, executor=executor)
        except (ValueError, RuntimeError, OSError, KeyError, ImportError) as exc:
            entry["error"] = f"{type(exc).__name__}: {exc}"
            out["agents"][a.name] = entry
            out["failures"].append({"controller": a.name, "scenario": "-", "seed": "-",
                                    "error": entry["error"]})
            continue
        out["agents"][a.name] = {**entry, **ev}
        out["failures"] += [f for f in ev["failures"]
                            if f not in out["failures"]]  # shared baselines: once
    out["wall_s"] = time.perf_counter() - t0
    return out


def count_runs(spec: AgentEvaluationSpec, agents: Sequence[Any]) -> int:
    """Runs :func:`run_agent_evaluation` will make (the progress bar's share).

    Parameters
    ----------
    spec : AgentEvaluationSpec
    agents : sequence of controllers.report.AgentSpec

    Returns
    -------
    int
        0 when disabled or without agent bundles.
    """
    from controllers.agent import is_bundle, read_manifest
    from controllers.evaluation import evaluation_runs, goal_scenarios

    if not spec.enabled:
        return 0
    groups: dict[str, list[Any]] = {}
    n_agents: dict[str, int] = {}
    for a in agents:
        if not is_bundle(a.path):
            continue
        try:
            m = read_manifest(a.path)
            scen = goal_scenarios(m["env"]["id"], m["env"]["kwargs"], fidelity=spec.fidelity,
                                  duration_s=spec.duration_s,
                                  control_period_s=spec.control_period_s,
                                  discard_s=spec.discard_s, roads=spec.goal_roads)
        except (ValueError, RuntimeError, OSError, KeyError):
            continue  # reported by run_agent_evaluation
        key = json.dumps(jsonable([dataclasses.asdict(s) for s in scen]), sort_keys=True)
        groups[key] = scen
        n_agents[key] = n_agents.get(key, 0) + 1
    return sum(evaluation_runs(scen, spec.test_roads, spec.calibration_roads, spec.compare,
                               n_agents[k]) for k, scen in groups.items())


# =======================================================================================
# What the report prints
# =======================================================================================
def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else f"{seeds[0]}"
    return ", ".join(map(str, seeds))


def evaluation_blocks(section: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """The agent evaluation section as blocks the HTML and Markdown writers render.

    Parameters
    ----------
    section : mapping
        :func:`run_agent_evaluation`'s result.

    Returns
    -------
    list of (kind, content)
        ``("p", text)``, ``("warn", text)``, ``("h3", text)``, ``("h4", text)``,
        ``("table", (head, body))`` and ``("pre", (summary, text))`` (the plain-text table
        that ``ces-train evaluate`` prints, :func:`controllers.evaluation_text.format_evaluation`).
    """
    from controllers.evaluation import (
        CALIBRATED_CONSTANT,
        GOAL_COMFORT_GAIN,
        GOAL_COMFORT_LOWER_BOUND,
        GOAL_TYRE_LOAD_INCREASE,
    )
    from controllers.evaluation_text import format_evaluation, interval_text

    n, m = section["test_roads"], section["calibration_roads"]
    blocks: list[tuple[str, Any]] = [("p", (
        f"Each agent bundle plays {n} reserved test road(s) per scenario (seeds "
        f"{_seed_text(section['seeds'])}, controllers.protocol: roads that no training, "
        "validation, gain tuning or yardstick calibration uses), and "
        f"{', '.join(section['compare'])} play the same roads. The best constant current "
        "is searched on these test roads (best_constant, the strictest yardstick) and on "
        f"{m} calibration road(s) (seeds {_seed_text(section['calibration_seeds'])}, "
        f"{CALIBRATED_CONSTANT}, the current one would ship); both are shown. Every change "
        "is paired (the same roads): mean(agent) / mean(other) - 1, with its 95 % "
        "bias-corrected and accelerated paired-bootstrap interval in brackets "
        "(scipy.stats.bootstrap, 10 000 resamples; controllers.protocol.paired_ratio_ci). "
        f"The goal: Wk RMS at least {100 * GOAL_COMFORT_GAIN:g} % below the yardstick's, "
        f"the interval's bound at least {100 * GOAL_COMFORT_LOWER_BOUND:g} % below, RMS "
        f"tyre load at most {100 * GOAL_TYRE_LOAD_INCREASE:+g} %; against "
        f"{REFERENCE_LAW}, matched when neither is above. Scenarios: the goal's, with "
        "each agent's own sensors, car and reward (what `ces-train evaluate` plays)."))]
    if not section["claim"]:
        blocks.append(("warn", (
            f"Only {n} test road(s) per scenario, fewer than the protocol's "
            f"{section['claim_test_roads']}: these figures are a quick look, not a claim.")))
    if not section["agents"]:
        blocks.append(("p", "No agent was evaluated (the section is disabled)."))
    for label, ev in section["agents"].items():
        blocks.append(("h3", label))
        if "skipped" in ev or "error" in ev:
            blocks.append(("warn", ev.get("skipped") or f"not evaluated: {ev['error']}"))
            continue
        a = ev["agent"]
        blocks.append(("p", (
            f"Bundle {ev['path']} ({a['name']}, {a['algo']}, decides every "
            f"{a['control_period_s'] * 1e3:g} ms, observes {a['observes']}); trained on "
            f"{a['trained_on']}.")))
        goal = ev.get("goal") or {}
        head = ["scenario", "agent against", "roads", "Wk RMS change [95 % CI]",
                "tyre-load change [95 % CI]", "verdict"]
        body = []
        for sc in ev["scenarios"]:
            name = sc["name"]
            bc = ev["best_constant_a"].get(name)
            cc = (ev.get("calibrated_constant_a") or {}).get(name)
            for what, block, cur in (("best constant, test roads", goal, bc),
                                     ("best constant, calibration roads",
                                      goal.get("calibrated"), cc)):
                if not block:
                    continue
                x = block[name]
                body.append([name, f"{what} ({cur:.2f} A)", str(x["comfort"]["roads"]),
                             interval_text(x["comfort"]), interval_text(x["tyre_load"]),
                             "goal met" if x["met"] else "goal not met"])
            vs = (goal.get("vs_skyhook") or {}).get(name)
            if vs:
                body.append([name, REFERENCE_LAW, str(vs["comfort"]["roads"]),
                             interval_text(vs["comfort"]), interval_text(vs["tyre_load"]),
                             "matched" if vs["matched"] else "not matched"])
        blocks.append(("table", (head, body)))
        for sc in ev["scenarios"]:
            name = sc["name"]
            blocks.append(("h4", (
                f"{name}: {sc['fidelity']} valve, {sc['control_period_s'] * 1e3:g} ms, "
                f"{sc['duration_s']:g} s (first {sc['discard_s']:g} s left out), mean over "
                f"{n} test roads")))
            head = ["controller", "a_wk RMS [m/s^2]", "F_dyn/F_st RMS [-]",
                    "dyn. travel RMS [mm]", "runs ok", "Wk vs best constant [95 % CI]",
                    "tyre load vs best constant [95 % CI]"]
            body = []
            pair = (ev.get("paired") or {}).get(name, {})
            for c, v in ev["means"][name].items():
                p = pair.get(c)
                body.append([c, _num(v["awk_rms_m_s2"], ".3f"),
                             _num(v["tyre_load_rms_ratio"], ".3f"),
                             _num(1e3 * v["travel_dynamic_rms_m"], ".1f"), str(v["runs_ok"]),
                             interval_text(p["awk_rms_m_s2"]) if p else "yardstick",
                             interval_text(p["tyre_load_rms_ratio"]) if p else "yardstick"])
            blocks.append(("table", (head, body)))
        blocks.append(("pre", ("as `ces-train evaluate` prints it", format_evaluation(ev))))
    return blocks


def _num(x: float, fmt: str) -> str:
    return format(x, fmt) if isinstance(x, int | float) and math.isfinite(x) else "-"
