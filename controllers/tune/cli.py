"""The command line of the gain tuning: ``python -m controllers.tune``.

Tunes the laws one after the other (each for its own objective, :data:`LAW_OBJECTIVES`,
unless ``--objective`` is given), shares the baselines between them, rewrites the gains
file after each law and prints a table.  Imports :mod:`argparse` and the other modules of
:mod:`controllers.tune`.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence

from ces_env.physics.damper import FIDELITIES
from controllers.base import MODES
from controllers.executors import EXECUTORS, make_executor
from controllers.tune.driver import default_scenario, tune
from controllers.tune.objective import OBJECTIVES, Baseline
from controllers.tune.results import DEFAULT_GAINS_PATH, TuneResult, save_tuned_gains
from controllers.tune.search import SEARCHES, TRIALS_PER_BATCH, format_point
from controllers.tune.space import LAWS, TUNED_LAWS

#: The objective each law is tuned for by default (the others: ``comfort``): groundhook is
#: a road-holding law (tuned for comfort it runs to its softest bound), the hybrid blends
#: the two (tuned for comfort it becomes pure skyhook, alpha = 1).
LAW_OBJECTIVES: dict[str, str] = {"groundhook": "road_holding", "hybrid": "balanced"}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m controllers.tune``."""
    p = argparse.ArgumentParser(prog="python -m controllers.tune",
                                description="Gain tuning of the semi-active laws on the "
                                            "real valve: ``python -m controllers.tune``.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--laws", nargs="+", default=list(TUNED_LAWS), choices=sorted(LAWS),
                   metavar="LAW", help=f"laws to tune, of {sorted(LAWS)}")
    p.add_argument("--objective", default=None, choices=OBJECTIVES,
                   help="one objective for every law (default: each law's own, "
                        f"{LAW_OBJECTIVES}, comfort for the others)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--duration-s", type=float, default=10.0, help="episode length [s]")
    p.add_argument("--discard-s", type=float, default=1.0,
                   help="start of each episode left out of the metrics [s]")
    p.add_argument("--road-class", default="C", help="ISO 8608 class")
    p.add_argument("--speed-m-s", type=float, default=20.0, help="[m/s]")
    p.add_argument("--fidelity", default="map", choices=FIDELITIES)
    p.add_argument("--check-fidelity", default="dynamic",
                   choices=(*FIDELITIES, "none"))
    p.add_argument("--mode", default="oracle", choices=MODES)
    p.add_argument("--grid-points", type=int, default=None,
                   help="grid points per variable (default by dimension, see --quick)")
    p.add_argument("--max-refine-evals", type=int, default=None)
    p.add_argument("--quick", action="store_true", help="coarser grid, shorter refinement")
    p.add_argument("--penalty-weight", type=float, default=10.0)
    p.add_argument("--comfort-share", type=float, default=0.5)
    p.add_argument("--processes", type=int, default=1,
                   help="local worker processes; with --executor ray, the CPUs of the Ray "
                        "started here")
    p.add_argument("--executor", default="local", choices=EXECUTORS,
                   help="where the batch evaluations run (ray: pip install "
                        "\"ces-env[scale]\")")
    p.add_argument("--address", default=None,
                   help="with --executor ray: a running cluster (auto, HOST:6379); default "
                        "a local Ray started here")
    p.add_argument("--search", default="grid", choices=SEARCHES,
                   help="grid and local refinement, or Optuna TPE (pip install "
                        "\"ces-env[search]\")")
    p.add_argument("--trials", type=int, default=None,
                   help="optuna: gain sets per law (default: the grid search's budget)")
    p.add_argument("--trials-per-batch", type=int, default=TRIALS_PER_BATCH,
                   help="optuna: gain sets per harness call")
    p.add_argument("--search-seed", type=int, default=0, help="optuna: sampler seed")
    p.add_argument("--out", default=str(DEFAULT_GAINS_PATH), help="gains file to write")
    return p


def _table(results: Sequence[TuneResult]) -> str:
    head = ["law", "gains", "map", "dynamic", "default map", "default dyn", "best const",
            "evals", "wall s"]
    body = []
    for r in results:
        cf = r.check_fidelity
        body.append([r.law, format_point(r.gains), f"{r.value:.4g}",
                     "-" if cf is None else f"{r.values[cf]:.4g}",
                     f"{r.default_values[r.fidelity]:.4g}",
                     "-" if cf is None else f"{r.default_values[cf]:.4g}",
                     f"{r.baseline[r.fidelity]['value']:.4g}", str(r.n_evaluations),
                     f"{r.wall_s:.0f}"])
    if results:
        head[2], head[4] = results[0].fidelity, f"default {results[0].fidelity}"
        cf = results[0].check_fidelity
        head[3], head[5] = (cf or "check"), f"default {cf or 'check'}"
    widths = [max(len(h), *(len(b[j]) for b in body)) if body else len(h)
              for j, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: tune the laws, write the gains file, print a table.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``; see :func:`build_parser`).

    Returns
    -------
    int
        The exit status, 0.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    a = build_parser().parse_args(argv)
    command = shlex.join(["python", "-m", "controllers.tune", *argv])
    sc = default_scenario(road_class=a.road_class, speed_m_s=a.speed_m_s,
                          duration_s=a.duration_s, discard_s=a.discard_s)
    check = None if a.check_fidelity == "none" else a.check_fidelity
    bases: dict[str, Baseline] = {}
    results: list[TuneResult] = []

    def say(line: str) -> None:
        print(line, flush=True)

    if a.address is not None and a.executor != "ray":
        build_parser().error(f"--address {a.address} needs --executor ray")
    try:
        ex = make_executor(a.executor, address=a.address,
                           processes=None if a.executor == "ray" and
                           (a.address is not None or a.processes == 1) else a.processes)
    except (ImportError, ValueError) as exc:
        build_parser().error(str(exc))

    print(f"tuning {a.laws} for {a.objective or 'each law its own objective'!r} on "
          f"{sc.name}, {a.duration_s:g} s, seeds {a.seeds}, search on {a.fidelity!r}, "
          f"check on {check!r}", flush=True)
    try:
        for law in dict.fromkeys(a.laws):
            objective = a.objective or LAW_OBJECTIVES.get(law, "comfort")
            r = tune(law, scenario=sc, seeds=a.seeds, objective=objective,
                     fidelity=a.fidelity, check_fidelity=check, mode=a.mode,
                     grid_points=a.grid_points, max_refine_evals=a.max_refine_evals,
                     quick=a.quick, penalty_weight=a.penalty_weight,
                     comfort_share=a.comfort_share, baselines=bases, progress=say,
                     command=command, executor=ex, search=a.search, n_trials=a.trials,
                     trials_per_batch=a.trials_per_batch, search_seed=a.search_seed)
            r.config["processes"] = a.processes
            for f in [a.fidelity] + ([check] if check else []):
                if f not in bases:
                    bases[f] = Baseline(**r.baseline[f]["references"])
            results.append(r)
            save_tuned_gains(results, a.out, command=command)
            say(f"[{law}] done in {r.wall_s:.1f} s: {format_point(r.gains)}")
    finally:
        ex.close()
    print(_table(results))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
