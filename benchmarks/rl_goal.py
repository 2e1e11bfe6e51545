"""The RL goal of issue 21 on the reserved test roads, for one or more agent bundles.

Every bundle is played through :func:`training.evaluate.evaluate_bundle` on the goal's
scenarios (dynamic valve, 1 ms, 10 s, first second discarded; ISO 8608 class C at
20 m/s and class D at 15 m/s) on ``--n-seeds`` reserved test roads (seeds 40000 on,
:mod:`training.protocol`), paired with the tuned laws and the best constant current
searched on the same roads and on ``--calibration-roads`` calibration roads.  The laws
and constants do not depend on the agent: they run once for all bundles (and are kept
in ``OUT/baselines.json``, reused by a later call on the same roads and scenarios).

Prints each bundle's evaluation (:func:`training.evaluate.format_evaluation`), then a
summary over the bundles (the training seeds of a recipe): per scenario the Wk gain
over the best constant with its 95 % paired-bootstrap interval, the tyre-load change,
the Wk and tyre-load change against ``skyhook[sensors]``, and on how many bundles the
goal is met.  Writes ``OUT/<bundle name>/evaluation.{json,txt}`` and
``OUT/summary.{json,md}``.

    python benchmarks/rl_goal.py BUNDLE [BUNDLE ...] --out results/rl-goal \\
        [--n-seeds 20] [--calibration-roads 20] [--processes 2] [--which best]
        [--roads reserved|validation]

``--roads validation`` plays validation roads 10100 on instead (beyond the ones training
validates on), to choose between recipes without looking at the reserved test roads.

About 1.5 minutes per scenario and controller-set of 20 roads on one core of the
project's 2-core machine; the best-constant searches (14 currents, twice) dominate.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ces_env.common.files import atomic_write_json, atomic_write_text
from ces_env.common.provenance import jsonable
from controllers.agent import read_manifest
from training.evaluate import (
    DEFAULT_COMPARE,
    REFERENCE_LAW,
    evaluate_baselines,
    evaluate_bundle,
    format_evaluation,
    goal_scenarios,
    percent_text,
    write_evaluation,
)
from training.protocol import (
    DEFAULT_TEST_ROADS,
    VALIDATION_SEED_BASE,
    calibration_seeds,
    reserved_test_seeds,
)


def _load_baselines(path: Path, key: dict) -> dict | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return data["baselines"] if data.get("key") == key else None


def summary_markdown(evals: list[dict]) -> str:
    """The summary table over bundles (module docstring).

    Parameters
    ----------
    evals : list of dict
        :func:`training.evaluate.evaluate_bundle` results.

    Returns
    -------
    str
        A Markdown table, one row per bundle and scenario, then the count of bundles
        that meet the goal.
    """
    lines = ["| bundle | scenario | Wk gain vs best constant [95 % CI] | tyre load change | "
             f"Wk vs {REFERENCE_LAW} | tyre load vs {REFERENCE_LAW} | goal |",
             "|---|---|---|---|---|---|---|"]
    met = 0
    for ev in evals:
        g = ev["goal"]
        for sc in ev["scenarios"]:
            x = g[sc["name"]]
            vs = g.get("vs_skyhook", {}).get(sc["name"])
            c = x["comfort"]
            gain = (f"{percent_text(x['comfort_gain'])} % [{percent_text(-c['high'])}, "
                    f"{percent_text(-c['low'])}]")
            law = (f"{percent_text(vs['comfort']['change'])} % | "
                   f"{percent_text(vs['tyre_load']['change'])} % | " if vs else "| | ")
            lines.append(f"| {Path(ev['bundle']).name} | {sc['name']} | {gain} | "
                         f"{percent_text(x['tyre_load_change'])} % | {law}"
                         + ("met" if x["met"] else "not met") + " |")
        met += bool(g["met"])
    seeds = evals[0]["seeds"]
    lines += ["", f"goal met on {met} of {len(evals)} bundles; {len(seeds)} reserved test "
                  f"roads per scenario (seeds {seeds[0]}-{seeds[-1]})"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.

    Returns
    -------
    int
        0, or 1 when a run failed.
    """
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bundles", nargs="+")
    p.add_argument("--out", default="results/rl-goal")
    p.add_argument("--n-seeds", type=int, default=DEFAULT_TEST_ROADS)
    p.add_argument("--calibration-roads", type=int, default=DEFAULT_TEST_ROADS)
    p.add_argument("--processes", type=int, default=None)
    p.add_argument("--which", choices=("best", "final"), default="best")
    p.add_argument("--roads", choices=("reserved", "validation"), default="reserved",
                   help="reserved test roads (40000 on: claims) or validation roads (10100 "
                        "on, beyond the ones training validates on: choosing a recipe "
                        "without looking at the test roads)")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = (reserved_test_seeds(args.n_seeds) if args.roads == "reserved"
             else [VALIDATION_SEED_BASE + 100 + j for j in range(args.n_seeds)])
    cal = calibration_seeds(args.calibration_roads) if args.calibration_roads else []
    env = {(m["env"]["id"], json.dumps(m["env"]["kwargs"], sort_keys=True))
           for m in (read_manifest(b) for b in args.bundles)}
    if len(env) != 1:
        raise SystemExit(f"the bundles train on different environments {sorted(env)}: "
                         "evaluate them in separate calls")
    env_id, kwargs = next(iter(env))
    scenarios = goal_scenarios(env_id, json.loads(kwargs))
    key = {"env_id": env_id, "env_kwargs": json.loads(kwargs), "seeds": seeds,
           "calibration_seeds": cal, "compare": list(DEFAULT_COMPARE)}
    cache = out / "baselines.json"
    t0 = time.perf_counter()
    baselines = _load_baselines(cache, key)
    if baselines is None:
        print(f"baselines: laws and best constants on {len(seeds)} roads ...", file=sys.stderr,
              flush=True)
        baselines = evaluate_baselines(scenarios, seeds, cal, processes=args.processes)
        atomic_write_json(cache, jsonable({"key": key, "baselines": baselines}))
        print(f"  {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    evals = []
    for b in args.bundles:
        t1 = time.perf_counter()
        ev = evaluate_bundle(b, scenarios, seeds, which=args.which, baselines=baselines)
        evals.append(ev)
        name = Path(b).name
        if name.startswith("seed_"):  # OUT/seed_<s> of ces-train train
            name = f"{Path(b).parent.name}-{name}"
        write_evaluation(ev, out / name)
        print(format_evaluation(ev))
        print(f"({time.perf_counter() - t1:.0f} s)\n", flush=True)
    text = summary_markdown(evals)
    print(text)
    atomic_write_text(out / "summary.md", text + "\n")
    atomic_write_json(out / "summary.json", jsonable(
        {"bundles": list(args.bundles), "which": args.which,
         "goal": [e["goal"] for e in evals], "seeds": seeds, "calibration_seeds": cal}))
    return 1 if any(e["failures"] for e in evals) else 0


if __name__ == "__main__":
    sys.exit(main())
