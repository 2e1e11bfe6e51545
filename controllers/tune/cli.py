"""The command line of the gain tuning: ``python -m controllers.tune``.

Tunes the laws one after the other (each for its own objective, :data:`LAW_OBJECTIVES`,
unless ``--objective`` is given), shares the baselines between them and prints a table.

* Every option is checked before anything runs (:func:`check_args`, :func:`check_out`):
  a bad value is one line, ``python -m controllers.tune: error: --seeds = -1 is outside
  the allowed range [0, 2147483647] (an integer)``, exit status 2.
* The gains go to ``--out``, default :data:`DEFAULT_OUT` (``results/tune/
  tuned_gains.json`` under the working directory); an existing file is replaced only
  with ``--overwrite``, so the shipped file is rewritten only by ``--out
  controllers/data/tuned_gains.json --overwrite``.  After each law the finished ones go
  to the partial file beside it (:func:`partial_path`); the end writes ``--out`` and
  removes the partial file.
* A write that fails goes to a fallback file (:func:`save_somewhere`) and says where, so a
  finished search is never lost to a bad path (exit status 1 when ``--out`` could not be
  written at the end).
* Ctrl-C and SIGTERM stop the search (exit 130 and 143,
  :class:`ces_env.common.cli.exit_status`) and say where the finished laws are.

Imports :mod:`argparse` and the other modules of :mod:`controllers.tune`.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shlex
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ces_env import __version__
from ces_env.common.cli import exit_status
from ces_env.common.validation import ValidationError, check_range, integer, path_like
from ces_env.physics.damper import FIDELITIES
from ces_env.roads.iso8608 import ISO8608_BAND_CYCLES_PER_M
from controllers.base import MODES
from controllers.executors import EXECUTORS, RayConnectionError, make_executor
from controllers.tune.driver import default_scenario, tune
from controllers.tune.objective import OBJECTIVES, Baseline
from controllers.tune.results import TuneResult, save_tuned_gains, tuned_gains_document
from controllers.tune.search import SEARCHES, TRIALS_PER_BATCH, format_point
from controllers.tune.space import LAWS, TUNED_LAWS

#: The program's name in its messages.
PROG = "python -m controllers.tune"

#: Where the gains go without ``--out`` (relative to the working directory).
DEFAULT_OUT = Path("results") / "tune" / "tuned_gains.json"

#: The objective each law is tuned for by default (the others: ``comfort``): groundhook is
#: a road-holding law (tuned for comfort it runs to its softest bound), the hybrid blends
#: the two (tuned for comfort it becomes pure skyhook, alpha = 1).
LAW_OBJECTIVES: dict[str, str] = {"groundhook": "road_holding", "hybrid": "balanced"}

#: Largest road seed (as in a ``ces-bench`` file) and largest Optuna sampler seed.
MAX_SEED, MAX_SEARCH_SEED = 2**31 - 1, 2**32 - 1
#: Most local worker processes (as a ``ces-bench`` file's ``processes``).
MAX_PROCESSES = 256
#: Shortest ISO 8608 road, ``speed x duration`` [m]: it must hold half the longest
#: wavelength of the band (:data:`ces_env.roads.iso8608.ISO8608_BAND_CYCLES_PER_M`).
MIN_ROAD_LENGTH_M = 0.5 / ISO8608_BAND_CYCLES_PER_M[0]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m controllers.tune``."""
    p = argparse.ArgumentParser(prog=PROG,
                                description="Gain tuning of the semi-active laws on the "
                                            "real valve: ``python -m controllers.tune``.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                   help="print the package version and exit")
    p.add_argument("--laws", nargs="+", default=list(TUNED_LAWS), choices=sorted(LAWS),
                   metavar="LAW", help=f"laws to tune, of {sorted(LAWS)}")
    p.add_argument("--objective", default=None, choices=OBJECTIVES,
                   help="one objective for every law (default: each law's own, "
                        f"{LAW_OBJECTIVES}, comfort for the others)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                   help=f"road seeds, distinct, in [0, {MAX_SEED}]")
    p.add_argument("--duration-s", type=float, default=10.0, help="episode length [s]")
    p.add_argument("--discard-s", type=float, default=1.0,
                   help="start of each episode left out of the metrics [s]")
    p.add_argument("--road-class", default="C", help="ISO 8608 class, A to H")
    p.add_argument("--speed-m-s", type=float, default=20.0,
                   help=f"[m/s]; speed x duration >= {MIN_ROAD_LENGTH_M:.4g} m (ISO 8608)")
    p.add_argument("--fidelity", default="map", choices=FIDELITIES,
                   help="valve model the search runs on")
    p.add_argument("--check-fidelity", default="dynamic",
                   choices=(*FIDELITIES, "none"),
                   help="valve model the tuned gains are checked on (none: not checked)")
    p.add_argument("--mode", default="oracle", choices=MODES,
                   help="what the laws measure: oracle (the true states) or the sensors")
    p.add_argument("--grid-points", type=int, default=None,
                   help="grid points per variable, >= 3 (default by dimension, see --quick)")
    p.add_argument("--max-refine-evals", type=int, default=None,
                   help="evaluations of the local refinement after the grid, >= 0 "
                        "(default by dimension, see --quick)")
    p.add_argument("--quick", action="store_true", help="coarser grid, shorter refinement")
    p.add_argument("--penalty-weight", type=float, default=10.0,
                   help="weight P of the travel penalty (travel beyond the passive "
                        "reference), >= 0")
    p.add_argument("--comfort-share", type=float, default=0.5,
                   help="share w of comfort in the balanced objective, in [0, 1]")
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
    p.add_argument("--trials-per-batch", type=int, default=None,
                   help=f"optuna: gain sets per harness call (default {TRIALS_PER_BATCH})")
    p.add_argument("--search-seed", type=int, default=None,
                   help="optuna: sampler seed (default 0)")
    p.add_argument("--out", default=str(DEFAULT_OUT),
                   help="gains file to write (the shipped one, "
                        "controllers/data/tuned_gains.json, needs --overwrite)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


def _env_error(exc: ValidationError, options: dict[str, str]) -> ValidationError:
    """An env-configuration error renamed to the option that set the field."""
    if exc.path in options:
        return exc.rebased(exc.path, options[exc.path])
    return ValidationError(f"{', '.join(options.values())}: {exc}")


def check_args(a: argparse.Namespace) -> None:
    """Check the options :func:`build_parser` parsed, before anything runs.

    Each value is checked with :mod:`ces_env.common.validation` under its option's name:
    the seeds (distinct integers in [0, :data:`MAX_SEED`]); the episode (a duration and
    an ISO 8608 class and speed as the env takes them, at least
    :data:`MIN_ROAD_LENGTH_M` of road, a discarded start in [0, duration)); the search
    (at least 3 grid points, refinement evaluations >= 0, a penalty weight >= 0, a
    comfort share in [0, 1]; the Optuna options only with ``--search optuna`` and Optuna
    installed, trials and batch sizes >= 1, a sampler seed in [0,
    :data:`MAX_SEARCH_SEED`]); the executor (1 to :data:`MAX_PROCESSES` processes,
    ``--address`` only with ``--executor ray`` and without ``--processes``).

    Parameters
    ----------
    a : argparse.Namespace
        What :func:`build_parser` parsed.

    Raises
    ------
    ValidationError
        The first bad value, naming its option and what is allowed
        (``--seeds = -1 is outside the allowed range [0, 2147483647] (an integer)``).
    """
    from ces_env.env.config import EnvConfig

    for s in a.seeds:
        integer("--seeds", s, 0, MAX_SEED)
    if len(set(a.seeds)) != len(a.seeds):
        raise ValidationError("--seeds", a.seeds, "has duplicates (each road seed once)")
    try:  # the env's own ranges, under the options' names
        EnvConfig().replace(fidelity=a.fidelity, episode_duration_s=a.duration_s,
                            action_mode="amperes",
                            road={"kind": "iso8608", "road_class": a.road_class,
                                  "speed_m_s": a.speed_m_s})
    except ValidationError as exc:
        raise _env_error(exc, {"EnvConfig.episode_duration_s": "--duration-s",
                               "EnvConfig.road.speed_m_s": "--speed-m-s",
                               "EnvConfig.road.road_class": "--road-class"}) from None
    length = a.speed_m_s * a.duration_s
    if length < MIN_ROAD_LENGTH_M:
        raise ValidationError("--duration-s", a.duration_s, (
            f"at --speed-m-s {a.speed_m_s:g} gives {length:g} m of road; an ISO 8608 road "
            f"needs speed x duration >= {MIN_ROAD_LENGTH_M:.4g} m (half its longest "
            "wavelength): raise --duration-s or --speed-m-s"))
    check_range("--discard-s", a.discard_s, 0.0, unit="s")
    if not a.discard_s < a.duration_s:
        raise ValidationError("--discard-s", a.discard_s, (
            f"must be below --duration-s {a.duration_s:g} (allowed range [0.0, "
            f"{a.duration_s:g}) s): nothing of the episode would be measured"))
    if a.grid_points is not None:
        integer("--grid-points", a.grid_points, 3)
    if a.max_refine_evals is not None:
        integer("--max-refine-evals", a.max_refine_evals, 0)
    check_range("--penalty-weight", a.penalty_weight, 0.0, unit="")
    check_range("--comfort-share", a.comfort_share, 0.0, 1.0, unit="")
    integer("--processes", a.processes, 1, MAX_PROCESSES)
    optuna_options = {"--trials": a.trials, "--trials-per-batch": a.trials_per_batch,
                      "--search-seed": a.search_seed}
    given = [k for k, v in optuna_options.items() if v is not None]
    if a.search != "optuna" and given:
        raise ValidationError(given[0], optuna_options[given[0]], (
            f"is an Optuna option: it needs --search optuna (got --search {a.search})"))
    if a.search == "optuna" and importlib.util.find_spec("optuna") is None:
        raise ValidationError("--search", a.search, "needs Optuna, which is not installed: "
                              'pip install "ces-env[search]"')
    for name in ("--trials", "--trials-per-batch"):
        if optuna_options[name] is not None:
            integer(name, optuna_options[name], 1)
    if a.search_seed is not None:
        integer("--search-seed", a.search_seed, 0, MAX_SEARCH_SEED)
    if a.address is not None and a.executor != "ray":
        raise ValidationError("--address", a.address,
                              f"needs --executor ray (got --executor {a.executor})")
    if a.address is not None and a.processes != 1:
        raise ValidationError("--processes", a.processes, (
            "sets the CPUs of a Ray started here; a cluster at --address has its own: "
            "drop one of them"))


def check_out(out: object, overwrite: bool) -> Path:
    """Check, before the search, that the gains file ``--out`` can be written.

    Parameters
    ----------
    out : str or os.PathLike
        The ``--out`` value.
    overwrite : bool
        ``--overwrite``: an existing file may be replaced.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ValidationError
        An empty path; one that names a directory (an existing one, or one ending in a
        separator); an existing file without ``overwrite``; something there that is not
        a regular file; a folder that is not a directory or cannot be written (the
        nearest existing one when the folders are still to be made).
    """
    text = path_like("--out", out)
    if text.endswith(("/", os.sep)) or Path(text).is_dir():
        raise ValidationError("--out", text, "is a directory; give a file name (e.g. "
                              f"{Path(text) / DEFAULT_OUT.name})")
    p = Path(text)
    if p.exists() or p.is_symlink():
        if not p.is_file():
            raise ValidationError("--out", text, "exists and is not a regular file")
        if not overwrite:
            raise ValidationError("--out", text, "exists; pass --overwrite to replace it "
                                  "(or choose another --out)")
    folder = p.absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise ValidationError("--out", text, f"cannot be made: {folder} is not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValidationError("--out", text,
                              f"cannot be written: no write permission in {folder}")
    return p


def partial_path(out: Path) -> Path:
    """The partial gains file beside ``out``: ``tuned_gains.json`` -> ``tuned_gains.partial.json``.

    Parameters
    ----------
    out : Path
        The ``--out`` file.

    Returns
    -------
    Path
        Where the finished laws go while the others are tuned.
    """
    return out.with_name(f"{out.stem}.partial{out.suffix or '.json'}")


def save_somewhere(results: Sequence[TuneResult], path: Path, command: str,
                   say: Callable[[str], None] | None = None) -> Path | None:
    """Write the gains file at ``path`` or, when that fails, at a fallback: never lose it.

    The fallbacks, in order: ``<stem>.unsaved-<time><suffix>`` beside ``path``, in the
    working directory, in the temporary directory.  Each failure is reported; when every
    write fails, the file's JSON is printed on stdout.

    Parameters
    ----------
    results : sequence of TuneResult
        The finished laws.
    path : Path
        Where the file should go.
    command : str
        The command line, recorded in the file.
    say : callable, optional
        Gets each message (default: a line on stderr).

    Returns
    -------
    Path or None
        Where the file was written (``path`` or a fallback); None when it was printed.
    """
    def stderr(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    say = say or stderr
    name = f"{path.stem}.unsaved-{time.strftime('%Y%m%dT%H%M%S')}{path.suffix or '.json'}"
    tried: list[Path] = []
    for where in (path, path.absolute().parent / name, Path.cwd() / name,
                  Path(tempfile.gettempdir()) / name):
        if where.absolute() in tried:
            continue
        tried.append(where.absolute())
        try:
            save_tuned_gains(results, where, command=command)
        except (OSError, ValueError) as exc:
            say(f"{PROG}: could not write {where}: {exc}")
            continue
        if where != path:
            say(f"{PROG}: the gains were written to {where} instead of {path}")
        return where
    say(f"{PROG}: no file could be written; the gains file follows on stdout")
    print(json.dumps(tuned_gains_document(results, command=command), indent=1))
    return None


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
        The exit status: 0 done; 1 the gains could not be written at ``--out`` (they are
        in the fallback file named on stderr); 2 a bad option (one line naming it); 130
        interrupted (Ctrl-C), 143 terminated (SIGTERM): the finished laws are in the
        partial file.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    a = build_parser().parse_args(argv)
    try:
        check_args(a)
        out = check_out(a.out, a.overwrite)
    except ValidationError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    command = shlex.join(["python", "-m", "controllers.tune", *argv])
    sc = default_scenario(road_class=a.road_class, speed_m_s=a.speed_m_s,
                          duration_s=a.duration_s, discard_s=a.discard_s)
    check = None if a.check_fidelity == "none" else a.check_fidelity
    optuna_kw = {"n_trials": a.trials,
                 "trials_per_batch": (TRIALS_PER_BATCH if a.trials_per_batch is None
                                      else a.trials_per_batch),
                 "search_seed": 0 if a.search_seed is None else a.search_seed}
    bases: dict[str, Baseline] = {}
    results: list[TuneResult] = []
    partial = partial_path(out)

    def say(line: str) -> None:
        print(line, flush=True)

    try:
        ex = make_executor(a.executor, address=a.address,
                           processes=None if a.executor == "ray" and
                           (a.address is not None or a.processes == 1) else a.processes)
        if a.address is not None:
            ex.connect()  # a cluster that is not there: one line, before any run
    except RayConnectionError as exc:
        print(f"{PROG}: error: --address {a.address}: {exc.reason}", file=sys.stderr)
        return 2
    except (ImportError, ValueError) as exc:
        print(f"{PROG}: error: --executor {a.executor}: {exc}", file=sys.stderr)
        return 2

    print(f"tuning {a.laws} for {a.objective or 'each law its own objective'!r} on "
          f"{sc.name}, {a.duration_s:g} s, seeds {a.seeds}, search on {a.fidelity!r}, "
          f"check on {check!r}", flush=True)
    saved: Path | None = None
    with exit_status(PROG, sigterm=True, bad_input=(ImportError,),
                     interrupted="; no law had finished, nothing was written") as status:
        try:
            for law in dict.fromkeys(a.laws):
                objective = a.objective or LAW_OBJECTIVES.get(law, "comfort")
                r = tune(law, scenario=sc, seeds=a.seeds, objective=objective,
                         fidelity=a.fidelity, check_fidelity=check, mode=a.mode,
                         grid_points=a.grid_points, max_refine_evals=a.max_refine_evals,
                         quick=a.quick, penalty_weight=a.penalty_weight,
                         comfort_share=a.comfort_share, baselines=bases, progress=say,
                         command=command, executor=ex, search=a.search, **optuna_kw)
                r.config["processes"] = a.processes
                for f in [a.fidelity] + ([check] if check else []):
                    if f not in bases:
                        bases[f] = Baseline(**r.baseline[f]["references"])
                results.append(r)
                saved = save_somewhere(results, partial, command)
                done = ", ".join(x.law for x in results)
                status.interrupted = (f"; the finished laws ({done}) are in "
                                      f"{saved if saved else 'the JSON printed above'}")
                say(f"[{law}] done in {r.wall_s:.1f} s: {format_point(r.gains)}")
        finally:
            ex.close()
    if status.code is not None:
        return status.code
    saved = save_somewhere(results, out, command)
    if saved == out:
        partial.unlink(missing_ok=True)
    print(_table(results))
    if saved != out:
        print(f"{PROG}: could not write --out {out}; the gains are in "
              f"{saved if saved else 'the JSON printed above'}", file=sys.stderr)
        return 1
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
