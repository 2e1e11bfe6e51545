"""The seed protocol: :func:`train` runs N independent runs, :func:`summarise` their summary.

``--seeds N`` trains N runs (one after the other, or as tasks of an executor,
:mod:`controllers.executors`), keeps the finished ones and resumes an interrupted one when
run again, then writes ``summary.json`` and ``summary.md``: per run its test and
best-validation figures, over runs their mean and 95 % bootstrap interval
(:func:`training.protocol.bootstrap_ci`).  Imports :mod:`training.run.single`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from ces_env.common.files import atomic_write_json
from ces_env.common.provenance import jsonable
from ces_env.common.validation import integer
from controllers.agent import MANIFEST_FILE, read_manifest
from controllers.executors import RayExecutor, TaskFailure, make_executor
from training.hyperparams import Hyperparams, load_hyperparams
from training.protocol import MAX_RUN_SEED, bootstrap_ci
from training.reference_returns import reference_for
from training.run.options import (
    CHECKPOINT_DIR,
    DEFAULT_OPTIONS,
    RUN_CONFIG_FILE,
    SUMMARY_FILE,
    RunOptions,
    check_vec_env,
)
from training.run.single import checkpoint_problem, read_run_config, resume_run, train_run


def train(algo: str, env_id: str, out: str | Path, *, hyperparams: str | Path | None = None,
          overrides: Sequence[str] = (), total_steps: int | None = None, seeds: int = 1,
          first_seed: int = 0, options: RunOptions = DEFAULT_OPTIONS,
          command: Sequence[str] | None = None, overwrite: bool = False,
          stream: TextIO | None = None, executor: Any = None,
          address: str | None = None,
          road_randomization: dict[str, Any] | None = None) -> dict[str, Any]:
    """The seed protocol: ``seeds`` independent runs at ``out/seed_<s>``, then a summary.

    Run again with the same arguments after an interruption, it keeps the runs that
    finished with this configuration, resumes the one that was interrupted (from its
    newest checkpoint) and trains the rest (``overwrite`` retrains them all).

    Parameters
    ----------
    algo : str
        Key of :data:`training.hyperparams.ALGOS`.
    env_id : str
        The environment id (the hyperparameter file's key).
    out : str or Path
        The protocol's directory (created): ``seed_<s>`` per run, then the summary.
    hyperparams : str or Path, optional
        The hyperparameter file; default the shipped one
        (:func:`training.hyperparams.load_hyperparams`).
    overrides : sequence of str
        ``key=value`` overrides (``--set``).
    total_steps : int, optional
        Training steps per run; default the file's ``n_timesteps``.
    seeds : int
        Number of runs, at least 1.
    first_seed : int
        Run seed of the first run; the run seeds ``first_seed .. first_seed + seeds - 1``
        must lie in [0, :data:`training.protocol.MAX_RUN_SEED`].
    options : RunOptions
        Validation, checkpoint and progress options of every run.
    command : sequence of str, optional
        The command line, recorded in each bundle.
    overwrite : bool
        Retrain every run, replacing its directory.
    stream : file-like, optional
        Progress lines (default stderr); the summary table is printed there only when
        it is given and ``options.progress`` is true.
    executor : {"local", "ray"} or controllers.executors.Executor, optional
        Where the runs go.  None or ``"local"``: one after the other in this process;
        ``"ray"``: one Ray task per run (``options.torch_threads`` CPUs each) on a local
        Ray started here (stopped at the end) or on the cluster at ``address``; on a
        cluster ``out`` must be a folder every node sees (a shared file system), since
        each task writes its bundle there.  An Executor instance is used as it is (a
        :class:`~controllers.executors.LocalExecutor` with workers should use
        ``start_method="spawn"``: torch is not fork-safe).  The runs, their bundles and
        the summary are the same whatever the executor (timings aside).
    address : str, optional
        With ``executor="ray"``: a running Ray cluster (``"auto"``, ``"HOST:6379"``).
    road_randomization : dict, optional
        Train on a road class and speed drawn per episode
        (:func:`training.hyperparams.with_road_randomization`).

    Returns
    -------
    dict
        The summary (also ``out/summary.json`` and ``out/summary.md``): per run its test
        and best-validation return per second, a_wk and tyre load; over runs their mean
        and 95 % bootstrap interval.

    Raises
    ------
    ValueError
        Bad seeds, an unknown ``executor``, or ``address`` without ``"ray"``.
    RuntimeError
        A run failed on the executor (the other runs finished and are kept: the same
        command trains only the failed ones again).
    """
    hp = load_hyperparams(algo, env_id, hyperparams, overrides, road_randomization)
    check_vec_env(hp, options)
    out = Path(out)
    seeds = integer("seeds", seeds, 1)
    if total_steps is not None:  # refused before anything is written
        integer("total_steps", total_steps, 1)
    last = first_seed + seeds - 1
    if first_seed < 0 or last > MAX_RUN_SEED:
        raise ValueError(f"run seeds {first_seed}..{last} must lie in [0, {MAX_RUN_SEED}]")
    if executor == "ray":
        ex = RayExecutor(address=address, cpus_per_task=options.torch_threads)
    else:
        ex = make_executor(executor, address=address)
    out.mkdir(parents=True, exist_ok=True)
    total = int(total_steps if total_steps is not None else hp.n_timesteps)
    run_seeds = list(range(first_seed, first_seed + seeds))
    jobs = [(hp, str(out / f"seed_{s}"), s, total, options,
             list(command) if command is not None else None, overwrite) for s in run_seeds]
    try:
        if ex.in_process:  # exceptions propagate as they are (bad hyperparameters, ...)
            manifests = [_seed_run(*job, stream=stream) for job in jobs]
        else:
            stream_ = stream or sys.stderr

            def done(k: int, res: Any) -> None:
                if options.progress:
                    what = (f"failed: {res.error}" if isinstance(res, TaskFailure) else
                            f"done: test {_dig(res, ('results', 'test', 'return_per_s')):+.3f}"
                            "/s")
                    print(f"[seed {run_seeds[k]}] {ex.name} task {what}", file=stream_,
                          flush=True)

            manifests = ex.map_groups(_seed_run, jobs, on_result=done)
            bad = [(s, m) for s, m in zip(run_seeds, manifests, strict=True)
                   if isinstance(m, TaskFailure)]
            if bad:
                raise RuntimeError("run(s) failed on the executor (the others are kept; the "
                                   "same command trains the failed ones again): " + "; ".join(
                                       f"seed {s}: {m.error}" for s, m in bad))
    finally:
        if ex is not executor:
            ex.close()
    return summarise(out, manifests, stream=stream if options.progress else None)


def _seed_run(hp: Hyperparams, run_dir: str | Path, s: int, total: int, options: RunOptions,
              command: Sequence[str] | None, overwrite: bool,
              stream: TextIO | None = None) -> dict[str, Any]:
    """One run of the seed protocol: kept (finished), resumed (interrupted) or trained.

    Returns
    -------
    dict
        The run's manifest.
    """
    run_dir = Path(run_dir)
    stream_ = stream or sys.stderr
    same = not overwrite and _same_run(run_dir, hp, s, total)
    if same and (run_dir / MANIFEST_FILE).is_file():
        if options.progress:
            print(f"[seed {s}] {run_dir} already trained with this configuration: kept",
                  file=stream_, flush=True)
        try:
            return read_manifest(run_dir)
        except ValueError as exc:
            raise ValueError(f"{exc}; --overwrite trains the run again") from None
    if same and any(checkpoint_problem(q, hp.normalize is not None) is None
                    for q in (run_dir / CHECKPOINT_DIR).glob("step_*") if q.is_dir()):
        if options.progress:
            print(f"[seed {s}] {run_dir} was interrupted: resuming", file=stream_, flush=True)
        return resume_run(run_dir, total, options, stream=stream)
    return train_run(hp, run_dir, s, total, options, command, overwrite=overwrite,
                     stream=stream)


def _same_run(run_dir: Path, hp: Hyperparams, seed: int, total: int) -> bool:
    """True when ``run_dir`` holds a run of this algorithm, env, hyperparameters, seed
    and total."""
    if not (run_dir / RUN_CONFIG_FILE).is_file():
        return False
    try:
        cfg = read_run_config(run_dir)
    except ValueError:  # damaged: not this run (train_run refuses to replace it blindly)
        return False
    return (cfg.get("algo") == hp.algo and cfg.get("env_id") == hp.env_id
            and cfg.get("hyperparams") == jsonable(hp.raw) and cfg.get("seed") == seed
            and cfg.get("total_steps") == total)


def summarise_dir(out: str | Path, stream: TextIO | None = None) -> dict[str, Any]:
    """:func:`summarise` of every finished run ``out/seed_*`` (after a resume).

    Parameters
    ----------
    out : str or Path
        The protocol's directory.
    stream : file-like, optional
        Where the summary table is printed; None: not printed.

    Returns
    -------
    dict
        :func:`summarise`'s summary.

    Raises
    ------
    FileNotFoundError
        No finished run (``seed_*/agent.json``).
    """
    out = Path(out)
    runs = sorted((p for p in out.glob("seed_*") if (p / MANIFEST_FILE).is_file()),
                  key=lambda p: int(p.name.split("_")[1]))
    if not runs:
        raise FileNotFoundError(f"{out}: no finished run (seed_*/{MANIFEST_FILE})")
    return summarise(out, [read_manifest(p) for p in runs],
                     stream=stream)


#: Per-run figures of the summary: key -> (where in the manifest, label).
SUMMARY_FIGURES = {
    "test_return_per_s": (("results", "test", "return_per_s"), "test return [1/s]"),
    "test_awk_rms_m_s2": (("results", "test", "awk_rms_m_s2"), "test a_wk RMS [m/s^2]"),
    "test_tyre_load_rms_ratio": (("results", "test", "tyre_load_rms_ratio"),
                                 "test F_dyn/F_st RMS"),
    "best_val_return_per_s": (("results", "best_validation_return_per_s"),
                              "best validation return [1/s]"),
    "steps_per_s": (("training", "steps_per_s"), "training steps/s"),
}


def _dig(d: Any, path: Sequence[str]) -> float:
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return math.nan
        d = d[k]
    try:
        return float(d)
    except (TypeError, ValueError):
        return math.nan


def summarise(out: str | Path, manifests: Sequence[dict[str, Any]],
              stream: TextIO | None = None) -> dict[str, Any]:
    """Mean and 95 % bootstrap interval over runs; writes ``summary.json`` and ``.md``.

    Parameters
    ----------
    out : str or Path
        Where ``summary.json`` and ``summary.md`` are written.
    manifests : sequence of dict
        The runs' manifests (``agent.json``), at least one; the first gives the algorithm,
        env and test roads.
    stream : file-like, optional
        Where the Markdown table is printed; None: not printed.

    Returns
    -------
    dict
        ``algo``, ``env_id``, ``n_runs``, ``runs`` (per run the
        :data:`SUMMARY_FIGURES`), ``over_runs`` (per figure ``mean``, ``ci95_low``,
        ``ci95_high``), ``test_road_seeds``, ``reference_returns``
        (:func:`training.reference_returns.reference_for`) and ``note``.
    """
    out = Path(out)
    runs = []
    for m in manifests:
        row = {"name": m["name"], "seed": m["seeds"]["run_seed"]}
        row.update({k: _dig(m, p) for k, (p, _) in SUMMARY_FIGURES.items()})
        runs.append(row)
    stats = {}
    for k in SUMMARY_FIGURES:
        mean, lo, hi = bootstrap_ci([r[k] for r in runs])
        stats[k] = {"mean": mean, "ci95_low": lo, "ci95_high": hi}
    m0 = manifests[0]
    ref = reference_for(m0["env"]["id"], m0["seeds"]["test_road_seeds"], m0["env"]["kwargs"])
    summary = {"algo": m0["algo"], "env_id": m0["env"]["id"], "n_runs": len(runs),
               "runs": runs, "over_runs": stats,
               "test_road_seeds": m0["seeds"]["test_road_seeds"],
               "reference_returns": ref,
               "note": "mean over runs with a 95 % percentile bootstrap interval (10 000 "
                       "resamples); the interval needs at least 2 runs"}
    atomic_write_json(out / SUMMARY_FILE, jsonable(summary), indent=1)
    text = summary_markdown(summary)
    (out / "summary.md").write_text(text + "\n")
    if stream is not None:
        print(text, file=stream, flush=True)
    return summary


def summary_markdown(summary: dict[str, Any]) -> str:
    """The summary as a Markdown table (runs, then mean [95 % CI]).

    Parameters
    ----------
    summary : dict
        :func:`summarise`'s summary.

    Returns
    -------
    str
        The table, then the reference returns on the same roads when known.
    """
    keys = list(SUMMARY_FIGURES)
    head = ["run", *(SUMMARY_FIGURES[k][1] for k in keys)]
    lines = [f"{summary['algo']} on {summary['env_id']}: {summary['n_runs']} run(s); test "
             f"roads {summary['test_road_seeds'][0]}..{summary['test_road_seeds'][-1]}", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in summary["runs"]:
        lines.append("| " + " | ".join([r["name"], *(f"{r[k]:.4g}" for k in keys)]) + " |")

    def fmt(s):
        if not math.isfinite(s["ci95_low"]):
            return f"{s['mean']:.4g}"
        return f"{s['mean']:.4g} [{s['ci95_low']:.4g}, {s['ci95_high']:.4g}]"

    lines.append("| mean [95 % CI] | " + " | ".join(fmt(summary["over_runs"][k])
                                                     for k in keys) + " |")
    ref = summary.get("reference_returns")
    if ref:
        lines += ["", "Reference returns on the same test roads (per second; "
                  "training/data/reference_returns.json):", ""]
        for name, v in ref["returns_per_s"].items():
            lines.append(f"- {name}: {v:+.4f}/s (a_wk {ref['awk_rms_m_s2'][name]:.3f} m/s^2)")
    return "\n".join(lines)
