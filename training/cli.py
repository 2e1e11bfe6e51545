"""``ces-train``: train RL damping controllers and evaluate their bundles.

``ces-train train --algo {sac,td3,ppo,tqc,ppo_lstm} [--env-id ID] [--hyperparams FILE]
[--total-steps N] [--seeds N] [--out DIR] [--set key=value ...] [--road-randomization
[CLASSES@SPEEDS]] [--vec-env dummy|batched] [--resume RUN_DIR] [--executor local|ray]
[--address ADDRESS]`` trains (:mod:`training.run`; ``--executor ray`` runs the
``--seeds`` runs as parallel Ray tasks, with the same bundles and summary; ``tqc`` and
``ppo_lstm``, sb3-contrib's TQC and RecurrentPPO, need ``pip install sb3-contrib``);
``ces-train evaluate PATH`` plays a bundle through the harness on held-out roads beside
the passive and tuned laws (:mod:`training.evaluate`); ``ces-train keys --algo ALGO``
lists the hyperparameter keys a file may use.

Exit status: 0 done; 1 evaluation with failed runs, or a run that failed on the
executor; 2 bad input (an unknown hyperparameter key, an existing output directory,
...); 130 interrupted (Ctrl-C), 143 terminated (SIGTERM): in both cases a training run
writes a checkpoint to ``--resume`` from first (SIGTERM is raised as Ctrl-C is); the
messages and statuses come from :class:`ces_env.common.cli.exit_status`.  May import
:mod:`training` and :mod:`controllers` (lazily, after the arguments are read) and
:mod:`ces_env`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from ces_env import DEPRECATED_IDS, TASK_IDS, __version__, current_id
from ces_env.common.cli import exit_status
from ces_env.physics.damper import FIDELITIES
from training.envs import VEC_ENVS

DEFAULT_ENV_ID = TASK_IDS["Comfort"]
#: ``--road-randomization`` without a value.
DEFAULT_ROAD_RANDOMIZATION = "B,C,D@10-30"
#: How long a cold numba cache takes to compile before the first step [min] (``map``
#: fidelity and the shell: a ``NUMBA_CACHE_DIR=$(mktemp -d)`` first step of the Comfort
#: preset took 71 s on the shared 2-core development machine; ``dynamic``, 58 s).
COMPILE_MINUTES = "1-2"


def _fidelity(env_id: str, env_kwargs: dict) -> str:
    """The valve fidelity ``gym.make(env_id, **env_kwargs)`` runs (nothing is built)."""
    from ces_env.env.config import EnvConfig
    from ces_env.env.presets import task_preset

    if "fidelity" in env_kwargs:
        return str(env_kwargs["fidelity"])
    try:
        return task_preset(env_id).config().fidelity
    except ValueError:  # not a preset: the default environment (or another package's)
        return EnvConfig().fidelity


def _compile_notice(fidelity: str) -> None:
    """Say once that the first step compiles, when the numba cache is cold."""
    from ces_env.common.numba_cache import compile_notice
    from ces_env.env.shell import shell_step
    from ces_env.physics.system import default_step_kernel

    kernel = default_step_kernel(fidelity) if fidelity in ("dynamic", "map", "linear") else None
    compile_notice("ces-train", (kernel, shell_step), COMPILE_MINUTES)


def parse_road_randomization(text: str) -> dict:
    """``--road-randomization CLASSES@SPEEDS`` -> RoadRandomization options.

    ``B,C,D@10-30``: a class among B, C, D (equal probability) and a speed uniform in
    [10, 30] m/s per episode; ``D@15``: class D at 15 m/s; ``B,C,D``: those classes at
    the default speeds (10-30 m/s).

    Parameters
    ----------
    text : str
        The option's value, ``CLASSES[@LO[-HI]]`` (speeds [m/s]).

    Returns
    -------
    dict
        ``{"classes": [...], "speeds_m_s": [lo, hi]}``, checked by
        :func:`training.envs.road_randomization_spec`.

    Raises
    ------
    ValueError
        Not of that form, or a bad class or speed (naming the field).
    """
    from training.envs import road_randomization_spec

    cls_text, _, speed_text = text.partition("@")
    spec: dict = {"classes": [c.strip() for c in cls_text.split(",") if c.strip()]}
    if speed_text:
        lo, sep, hi = speed_text.partition("-")
        try:
            spec["speeds_m_s"] = [float(lo), float(hi if sep else lo)]
        except ValueError:
            raise ValueError(f"--road-randomization {text!r}: the speeds must be LO-HI or "
                             "one speed [m/s], e.g. B,C,D@10-30") from None
    try:
        return road_randomization_spec(spec, where="--road-randomization")
    except ValueError as exc:
        raise ValueError(f"{exc} (from {text!r}; form CLASSES@LO-HI, e.g. B,C,D@10-30)"
                         ) from None


def count_arg(lo: int, hi: int | None = None):
    """An argparse ``type``: an integer in ``[lo, hi]``, else a parse-time error that gives
    the allowed range (``argument --seeds: 0 is outside the allowed range [1, inf]``).

    Parameters
    ----------
    lo : int
        The smallest value allowed.
    hi : int, optional
        The largest; None: unbounded.

    Returns
    -------
    callable
        ``text -> int``, raising ``argparse.ArgumentTypeError``.
    """
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(
                f"{value} is outside the allowed range [{lo}, {'inf' if hi is None else hi}]")
        return value

    parse.__name__ = "integer"
    return parse


def _train(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from controllers.executors import RayConnectionError
    from training.hyperparams import HyperparamError
    from training.run import RunOptions, resume_run, summarise_dir, train

    opts = dict(eval_freq=args.eval_freq, n_eval_episodes=args.eval_episodes,
                n_test_episodes=args.test_episodes, checkpoint_freq=args.checkpoint_freq,
                progress=args.progress, tensorboard=args.tensorboard,
                torch_threads=args.torch_threads, vec_env=args.vec_env,
                select_by=args.select_by)
    opts = {k: v for k, v in opts.items() if v is not None}
    command = ["ces-train", *argv]
    with exit_status("ces-train", failed=(RuntimeError,), sigterm=True,
                     bad_input=(HyperparamError, FileExistsError, FileNotFoundError,
                                ValueError, ImportError)) as status:
        if args.resume:
            given = {"--algo": args.algo, "--env-id": args.env_id, "--set": args.set,
                     "--hyperparams": args.hyperparams, "--seeds": args.seeds,
                     "--road-randomization": args.road_randomization,
                     "--executor": args.executor != "local", "--address": args.address}
            bad = [k for k, v in given.items() if v]
            if bad:
                print(f"ces-train: --resume continues a run with its own configuration; "
                      f"drop {', '.join(bad)}", file=sys.stderr)
                return 2
            options = None
            if opts:
                import dataclasses

                from training.run import CHECKPOINT_DIR, STATE_FILE
                from training.run.single import read_run_config

                run_dir = Path(args.resume)
                if (run_dir / STATE_FILE).is_file() and run_dir.parent.name == CHECKPOINT_DIR:
                    run_dir = run_dir.parent.parent
                base = read_run_config(run_dir)["options"]
                options = dataclasses.replace(RunOptions(**base), **opts)
            _compile_notice("map")
            m = resume_run(args.resume, args.total_steps, options)
            run_dir = Path(args.resume)
            if run_dir.name.startswith("step_"):
                run_dir = run_dir.parent.parent
            summarise_dir(run_dir.parent, stream=sys.stdout)
            print(f"resumed {m['name']} to {m['training']['steps_done']:,} steps")
            return 0
        algo = args.algo or "sac"
        env_id = args.env_id or DEFAULT_ENV_ID
        if env_id.removeprefix("ces_env:") in DEPRECATED_IDS:
            print(f"ces-train: --env-id {env_id} is deprecated: training "
                  f"{current_id(env_id)}, the same environment (docs/changelog.md)",
                  file=sys.stderr)
            env_id = current_id(env_id)
        from training.envs import is_full_car

        if is_full_car(env_id) and args.vec_env is None:
            opts["vec_env"] = "batched"  # N full cars in one compiled call, 4x DummyVecEnv
        task = "fullcar" if is_full_car(env_id) else env_id.split("/")[-1].split("-")[1]
        out = args.out or f"runs/{algo}-{task}"
        sets = [s for group in (args.set or []) for s in group]
        if args.address is not None and args.executor != "ray":
            print(f"ces-train: --address {args.address} needs --executor ray",
                  file=sys.stderr)
            return 2
        road = (parse_road_randomization(args.road_randomization)
                if args.road_randomization else None)
        try:
            from training.hyperparams import load_hyperparams
            from training.run.options import check_vec_env

            # checked here too (train checks again) so that a bad value is refused before
            # the compile notice, and the notice names the fidelity that will compile
            hp = load_hyperparams(algo, env_id, args.hyperparams, sets, road)
            check_vec_env(hp, RunOptions(**opts))
            _compile_notice(_fidelity(env_id, hp.env_kwargs))
            train(algo, env_id, out, hyperparams=args.hyperparams, overrides=sets,
                  total_steps=args.total_steps, seeds=1 if args.seeds is None else args.seeds,
                  first_seed=args.first_seed, options=RunOptions(**opts), command=command,
                  overwrite=args.overwrite, stream=sys.stdout, executor=args.executor,
                  address=args.address, road_randomization=road)
        except RayConnectionError as exc:
            print(f"ces-train: --address {args.address}: {exc.reason}", file=sys.stderr)
            return 2
        except HyperparamError as exc:
            if args.env_id is not None and "no entry for env id" in str(exc):
                raise HyperparamError(f"--env-id {args.env_id}: {exc}") from None
            raise
    if status.code is not None:
        return status.code
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from controllers.agent import read_manifest
    from training.evaluate import (
        GOAL_ROADS,
        evaluate_bundle,
        format_evaluation,
        goal_scenarios,
        write_evaluation,
    )
    from training.protocol import calibration_seeds, reserved_test_seeds

    with exit_status("ces-train", bad_input=(ValueError, FileNotFoundError, ImportError),
                     sigterm=True) as status:
        m = read_manifest(args.path)
        roads = GOAL_ROADS
        if args.road:
            roads = []
            for item in args.road:
                try:
                    cls, speed = item.split("@")
                    roads.append((f"{cls}-{float(speed):g}mps", cls, float(speed)))
                except ValueError:
                    print(f"ces-train: --road {item!r}: must be CLASS@SPEED, e.g. C@20",
                          file=sys.stderr)
                    return 2
        scen = goal_scenarios(m["env"]["id"], m["env"]["kwargs"], fidelity=args.fidelity,
                              duration_s=args.duration, control_period_s=args.control_period,
                              discard_s=args.discard, roads=roads)
        seeds = args.seeds if args.seeds else reserved_test_seeds(args.n_seeds)
        cal = calibration_seeds(args.calibration_roads) if args.calibration_roads else []
        _compile_notice(args.fidelity)
        ev = evaluate_bundle(args.path, scen, seeds, compare=args.compare, which=args.which,
                             processes=args.processes, progress=args.progress,
                             calibration=cal, run_timeout_s=args.run_timeout)
    if status.code is not None:
        return status.code
    print(format_evaluation(ev))
    if args.out:
        write_evaluation(ev, args.out)
        print(f"wrote {args.out}/evaluation.json, metrics.csv, evaluation.txt")
    return 1 if ev["failures"] else 0


def _keys(args: argparse.Namespace) -> int:
    from training.hyperparams import ZOO_KEYS, allowed_keys, default_hyperparams_path

    keys = allowed_keys(args.algo)
    print(f"{args.algo} ({default_hyperparams_path(args.algo)}): rl-zoo3 keys "
          f"{', '.join(k for k in keys if k in ZOO_KEYS)}; algorithm arguments "
          f"{', '.join(k for k in keys if k not in ZOO_KEYS)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The ``ces-train`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (module docstring: 0 done, 1 failed runs, 2 bad input, 130
        interrupted, 143 terminated).
    """
    from training.evaluate import DEFAULT_COMPARE
    from training.hyperparams import ALGOS
    from training.protocol import DEFAULT_TEST_ROADS, MAX_RUN_SEED, RESERVED_TEST_SEED_BASE
    from training.run import RunOptions
    from training.run.options import SELECTION_SCORES

    argv = list(sys.argv[1:] if argv is None else argv)
    d = RunOptions()
    p = argparse.ArgumentParser(prog="ces-train", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                   help="print the package version and exit")
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train agents (the seed protocol) and write bundles",
                       description="Train --seeds N independent agents; each run writes a "
                                   "bundle at OUT/seed_<s>; then OUT/summary.json and .md.")
    t.add_argument("--algo", choices=sorted(ALGOS), default=None, help="default sac")
    t.add_argument("--env-id", default=None,
                   help=f"registered id (default {DEFAULT_ENV_ID}); presets: "
                        f"{', '.join(TASK_IDS.values())}")
    t.add_argument("--hyperparams", default=None, metavar="FILE",
                   help="rl-zoo3-format YAML keyed by env id (default "
                        "training/hyperparams/<algo>.yml)")
    t.add_argument("--total-steps", type=count_arg(1), default=None,
                   help="training steps per run (default the file's n_timesteps)")
    t.add_argument("--seeds", type=count_arg(1, MAX_RUN_SEED + 1), default=None,
                   help="independent runs (default 1)")
    t.add_argument("--first-seed", type=count_arg(0, MAX_RUN_SEED), default=0,
                   help=f"seed of the first run, in [0, {MAX_RUN_SEED}]")
    t.add_argument("--out", default=None, help="output directory (default runs/<algo>-<task>)")
    t.add_argument("--set", nargs="+", action="append", metavar="KEY=VALUE",
                   help="override hyperparameters (YAML values; dotted keys into env_kwargs, "
                        "normalize, policy_kwargs)")
    t.add_argument("--road-randomization", nargs="?", const=DEFAULT_ROAD_RANDOMIZATION,
                   default=None, metavar="CLASSES@LO-HI",
                   help="train on an ISO 8608 class and a speed drawn per episode (classes "
                        "equally likely, speed uniform in [LO, HI] m/s; default "
                        f"{DEFAULT_ROAD_RANDOMIZATION}); validation and test stay on the "
                        "env id's road; not with --vec-env batched")
    t.add_argument("--resume", default=None, metavar="RUN_DIR",
                   help="continue a run (OUT/seed_<s>) from its newest checkpoint")
    t.add_argument("--overwrite", action="store_true", help="replace existing run directories")
    t.add_argument("--eval-freq", type=count_arg(0), default=None,
                   help=f"steps between validations (default {d.eval_freq}; 0: only at the "
                        "start and the end)")
    t.add_argument("--eval-episodes", type=count_arg(1), default=None,
                   help=f"validation roads (default {d.n_eval_episodes})")
    t.add_argument("--test-episodes", type=count_arg(1), default=None,
                   help=f"test roads of the final evaluation (default {d.n_test_episodes})")
    t.add_argument("--checkpoint-freq", type=count_arg(0), default=None,
                   help=f"steps between checkpoints (default {d.checkpoint_freq}; 0: only "
                        "the one written on Ctrl-C)")
    t.add_argument("--select-by", choices=("auto", *SELECTION_SCORES), default=None,
                   help="what chooses the bundle's best model: validation_return (the env "
                        "id's return on its own road) or road_relative (the road-relative "
                        "return on every class of the road randomisation, goal-aligned); "
                        "default auto: road_relative when the run has a road-relative "
                        "reward")
    t.add_argument("--torch-threads", type=count_arg(1), default=None,
                   help=f"torch threads (default {d.torch_threads})")
    tb = t.add_mutually_exclusive_group()
    tb.add_argument("--tensorboard", dest="tensorboard", action="store_true", default=None,
                    help="TensorBoard logs in RUN/tb (default: when tensorboard is installed)")
    tb.add_argument("--no-tensorboard", dest="tensorboard", action="store_false",
                    help="no TensorBoard logs")
    t.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="progress lines while training (default: on)")
    t.add_argument("--vec-env", choices=VEC_ENVS, default=None,
                   help="training envs: dummy (SB3 DummyVecEnv over single envs, default; "
                        "takes env_wrapper) or batched (all cars in two compiled calls a "
                        "step, ces_env.env.sb3; the same episodes; no observation wrapper or "
                        "road randomisation)")
    t.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local: the runs one after the other here; ray: one Ray task per "
                        "run, in parallel (pip install \"ces-env[scale]\")")
    t.add_argument("--address", default=None,
                   help="with --executor ray: a running cluster (auto, HOST:6379; OUT must "
                        "be on a file system every node sees); default a local Ray")

    e = sub.add_parser("evaluate", help="a bundle through the harness vs the passive and "
                                        "tuned laws, on held-out roads")
    e.add_argument("path", help="the bundle directory (OUT/seed_<s>)")
    e.add_argument("--which", choices=("best", "final"), default="best",
                   help="the bundle's model: best (chosen by validation) or final "
                        "(default best)")
    e.add_argument("--fidelity", choices=FIDELITIES, default="dynamic",
                   help="valve model of the scenarios (default dynamic)")
    e.add_argument("--control-period", type=float, default=1e-3, metavar="S",
                   help="scenario control period [s] (default 0.001; must divide the agent's)")
    e.add_argument("--duration", type=float, default=10.0, metavar="S",
                   help="episode length [s] (default 10)")
    e.add_argument("--discard", type=float, default=1.0, metavar="S",
                   help="start of each episode left out of the metrics [s] (default 1)")
    e.add_argument("--road", nargs="+", default=None, metavar="CLASS@SPEED",
                   help="ISO 8608 roads, e.g. C@20 D@15 (default: the goal's)")
    e.add_argument("--seeds", type=int, nargs="+", default=None,
                   help="road seeds (default the first --n-seeds reserved test seeds, "
                        f"{RESERVED_TEST_SEED_BASE} on: training.protocol)")
    e.add_argument("--n-seeds", type=int, default=DEFAULT_TEST_ROADS,
                   help=f"reserved test roads per scenario (default {DEFAULT_TEST_ROADS})")
    e.add_argument("--calibration-roads", type=int, default=DEFAULT_TEST_ROADS, metavar="N",
                   help="roads (seeds from 30000) on which best_constant[calibrated] is "
                        f"searched (default {DEFAULT_TEST_ROADS}; 0: not run)")
    e.add_argument("--compare", nargs="*", default=list(DEFAULT_COMPARE),
                   help=f"laws beside the agent (default {' '.join(DEFAULT_COMPARE)})")
    e.add_argument("--processes", type=int, default=None,
                   help="worker processes for the laws and the agent (2 or more: a run "
                        "that crashes costs only its own rows); default: this process")
    e.add_argument("--run-timeout", type=float, default=None, metavar="S",
                   help="wall-time limit of each run [s]; a run over it is killed and "
                        "reported as a failed row (default: 600 s + 60 s per simulated "
                        "second on worker processes; none in this process; a given limit "
                        "runs in one worker process at least)")
    e.add_argument("--progress", action=argparse.BooleanOptionalAction, default=False,
                   help="a line per run (default: off)")
    e.add_argument("--out", default=None, help="write evaluation.json, metrics.csv there")

    k = sub.add_parser("keys", help="the hyperparameter keys of an algorithm")
    k.add_argument("--algo", choices=sorted(ALGOS), default="sac",
                   help="the algorithm (default sac)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="ces-train: %(message)s")
    if args.command == "train":
        return _train(args, argv)
    if args.command == "evaluate":
        return _evaluate(args)
    return _keys(args)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
