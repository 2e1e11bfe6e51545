"""``ces-bench``: the ride and handling report's command line (:mod:`controllers.report`).

Exit statuses and messages come from :class:`ces_env.common.cli.exit_status`.  May import
:mod:`controllers.report` (after the arguments are read) and :mod:`ces_env.common`.
"""

from __future__ import annotations

import argparse
import re
import sys
import time

from ces_env import __version__
from ces_env.common.cli import exit_status
from ces_env.common.files import out_dir_problem

#: How long a cold numba cache takes to compile before the first run [min] (the dynamic
#: and map fidelities and the shell: ``NUMBA_CACHE_DIR=$(mktemp -d)`` runs of their first
#: step on the shared 2-core development machine, about 1 min each).
COMPILE_MINUTES = "2"


def blame_option(message: str, source: str, given: dict[str, str]) -> str:
    """A configuration error caused by a command-line override, blamed on the option.

    Parameters
    ----------
    message : str
        The :class:`controllers.report.ConfigError` message, ``"<source>: <key>..."``.
    source : str
        The configuration file the message names first.
    given : dict
        Top-level configuration key -> the option text that replaced it
        (``{"seeds": "--seeds -1"}``), for the options given only; ``"agent"`` (a bad
        bundle: ``"agent PATH: ..."``) -> ``"--agent"``.

    Returns
    -------
    str
        ``"--seeds -1: seeds[0] = -1 is outside ..."`` (``"--agent PATH: ..."``) when the
        key is one ``given`` replaced; else ``message`` unchanged (the file is to blame).
    """
    rest = message.removeprefix(f"{source}: ")
    key = re.match(r"\w+", rest)
    if rest == message or not key or key.group(0) not in given:
        return message
    if key.group(0) == "agent":  # "agent PATH: ...": the message names the value itself
        return given["agent"] + rest[len("agent"):]
    return f"{given[key.group(0)]}: {rest}"


def main(argv: list[str] | None = None) -> int:
    """``ces-bench [--config FILE] [--out DIR] [--overwrite] [--agent PATH ...]
    [--controller REF ...] [--executor local|ray] [--address ADDRESS] [--run-timeout S]
    [--test-roads N] [--no-agent-evaluation]``, or ``ces-bench --suite NAME ...``
    (:func:`suite_main`: the frozen benchmark suite and its leaderboard).

    Runs a scenario set against controllers and seeds and writes the report directory
    (:mod:`controllers.report`): ``index.html``, ``report.md``, ``metrics.csv``,
    ``metrics.json``, ``config.json`` and the PNG figures; prints a progress bar and the
    summary table.  Without ``--config`` it runs the shipped default set
    (``controllers/data/bench_default.yaml``).  ``--executor ray`` runs the groups as Ray
    tasks (:mod:`controllers.executors`) on a local Ray started here or, with
    ``--address``, on a running cluster; the rows are the same as a local run's.
    Agents run in the worker processes (or Ray tasks) like the laws, each in runs of its
    own: one that crashes, exits or hangs costs its own rows only.  ``--run-timeout S``
    limits each run to S seconds of wall time (default
    :func:`controllers.harness.run_time_limit_s`, far above any valid run; with
    ``--processes 1`` no default limit, and a given one runs everything in one worker
    process); a run over it is an error row ``TimeLimitExceeded``.
    With agents, each agent bundle is also evaluated on ``--test-roads N`` reserved test
    roads per scenario (default 20, the configuration's ``agent_evaluation``;
    :mod:`controllers.report.agent_evaluation`), printed as ``ces-train evaluate`` prints
    it; fewer than 20 roads are allowed and are said to be no claim;
    ``--no-agent-evaluation`` skips it.  ``--controller REF`` adds a third party's
    controller (:mod:`controllers.report.submission`: an entry point of the group
    ``ces_env.controllers`` or ``module:attr``, a zero-argument factory of a
    :class:`controllers.base.Controller`).
    Exit status 0 when the report is written, 1 when it is written but some runs raised,
    crashed or ran over their time limit,
    2 on bad input, a non-empty output directory (without ``--overwrite``) or an
    ``--address`` where no cluster answers (within
    :data:`controllers.executors.ray_cluster.CONNECT_TIMEOUT_S`), 130 when
    interrupted (Ctrl-C), 143 on SIGTERM (in both cases the worker processes are stopped
    and nothing is left at ``--out``).  Hidden ``.<out>.partial-*`` directories that a
    killed run (SIGKILL) left are removed at the start of the next run
    (:func:`controllers.report.directory.report_dir_lock`).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status (above).
    """
    from controllers.report import DEFAULT_CONFIG_PATH, DEFAULT_OUT, known_controllers

    parser = argparse.ArgumentParser(
        prog="ces-bench",
        description="Benchmark report: controllers x scenarios x seeds on the CES quarter car.",
        epilog=f"known controllers: {', '.join(known_controllers())}",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                        help="print the package version and exit")
    parser.add_argument("--config", default=None, metavar="FILE",
                        help="scenario set (.yaml, .toml or .json); default "
                             f"{DEFAULT_CONFIG_PATH.name} (shipped)")
    parser.add_argument("--out", default=None,
                        help=f"report directory (default {DEFAULT_OUT}; with --suite "
                             "results/suite-NAME[-development])")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing report directory")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, metavar="SEED",
                        help="replace the configuration's seeds")
    parser.add_argument("--controllers", nargs="+", default=None, metavar="NAME",
                        help="replace the configuration's controllers by these laws")
    parser.add_argument("--processes", type=int, default=None,
                        help="worker processes (default: the configuration's); with "
                             "--executor ray, the CPUs of the Ray started here")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="where the runs go: local worker processes (default) or Ray "
                             "tasks (pip install \"ces-env[scale]\")")
    parser.add_argument("--address", default=None, metavar="ADDRESS",
                        help="with --executor ray: a running Ray cluster (auto, "
                             "HOST:6379 or ray://HOST:10001); default: start a local Ray")
    parser.add_argument("--agent", action="append", default=[], metavar="PATH",
                        help="a trained agent: a ces-train bundle directory (played "
                             "with its normalisation and control period; the row is "
                             "labelled with what it observes) or a bare stable-baselines3 "
                             ".zip; repeatable; with --full-car: a bundle trained on "
                             "ces_env/SemiActiveFullCar-v1, played beside the laws")
    parser.add_argument("--agent-name", action="append", default=[], metavar="NAME",
                        help="label of the matching --agent (default: a bundle's "
                             "<name>[<mode>], a file's name)")
    parser.add_argument("--run-timeout", type=float, default=None, metavar="S",
                        help="wall-time limit of each run [s]; a run over it is killed "
                             "and reported as a failed row (default: 600 s + 60 s per "
                             "simulated second; none with --processes 1)")
    parser.add_argument("--test-roads", type=int, default=None, metavar="N",
                        help="reserved test roads per scenario of the agent evaluation "
                             "(default 20; fewer is no claim)")
    parser.add_argument("--no-agent-evaluation", action="store_true",
                        help="skip the agents' evaluation on reserved test roads")
    parser.add_argument("--no-frequency", action="store_true",
                        help="skip the variance-gain runs")
    parser.add_argument("--full-car", action="store_true",
                        help="the full-car report instead (controllers.report.full_car: "
                             "four-corner laws, roads, bump and manoeuvres; a few minutes)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                        help="a progress bar on stderr (default: on)")
    parser.add_argument("--controller", action="append", default=[], metavar="REF",
                        help="a third party's controller: an entry point of the group "
                             "ces_env.controllers, or module:attr, a zero-argument factory "
                             "returning a controllers.base.Controller; repeatable")
    parser.add_argument("--suite", default=None, metavar="NAME",
                        help="run the frozen benchmark suite NAME (v1) and write its "
                             "leaderboard (leaderboard.md, leaderboard.json) with the "
                             "report; default controllers: the tuned default laws")
    parser.add_argument("--split", choices=("held-out", "development"), default=None,
                        help="with --suite: the roads (default held-out, the claims; "
                             "development: the public roads to tune on)")
    args = parser.parse_args(argv)
    if args.suite is not None:
        return suite_main(args, argv)
    if args.split is not None:
        print(f"ces-bench: --split {args.split} needs --suite", file=sys.stderr)
        return 2
    args.out = args.out or DEFAULT_OUT

    from controllers.report import (
        ConfigError,
        ReportExistsError,
        apply_overrides,
        load_config,
        run_and_write,
    )
    from controllers.report.directory import report_dir_lock

    problem = out_dir_problem(args.out, args.overwrite)
    if problem:
        print(f"ces-bench: {problem}", file=sys.stderr)
        return 2
    if args.full_car:  # its own scenario set and laws: controllers/report/full_car.py
        from controllers.report.full_car import main_full_car

        return main_full_car(args.out, args.overwrite, args.progress,
                             ["ces-bench", *(sys.argv[1:] if argv is None else argv)],
                             agents=args.agent)
    if len(args.agent_name) > len(args.agent):
        print("ces-bench: more --agent-name than --agent", file=sys.stderr)
        return 2
    if args.address is not None and args.executor != "ray":
        print(f"ces-bench: --address {args.address} needs --executor ray (got --executor "
              f"{args.executor})", file=sys.stderr)
        return 2
    if args.run_timeout is not None and not (args.run_timeout > 0
                                             and args.run_timeout < float("inf")):
        print(f"ces-bench: --run-timeout {args.run_timeout:g}: allowed: a number of "
              "seconds > 0", file=sys.stderr)
        return 2
    if args.test_roads is not None and args.test_roads < 1:
        print(f"ces-bench: --test-roads {args.test_roads}: allowed: an integer >= 1 (20 by "
              "default; fewer than 20 roads are no claim)", file=sys.stderr)
        return 2
    if args.address is not None and args.processes is not None:
        print("ces-bench: --processes sets the CPUs of a Ray started here; a cluster at "
              "--address has its own: drop one of them", file=sys.stderr)
        return 2
    executor = None
    if args.executor == "ray":
        from controllers.executors import RayConnectionError, RayExecutor

        try:
            executor = RayExecutor(address=args.address, num_cpus=args.processes)
            if args.address is not None:
                executor.connect()  # a cluster that is not there: one line, before any run
        except RayConnectionError as exc:
            print(f"ces-bench: --address {args.address}: {exc.reason}", file=sys.stderr)
            return 2
        except (ImportError, ValueError) as exc:
            print(f"ces-bench: --executor ray: {exc}", file=sys.stderr)
            return 2
    names = args.agent_name + [None] * (len(args.agent) - len(args.agent_name))
    t0 = time.perf_counter()
    with exit_status("ces-bench", bad_input=(ConfigError, ReportExistsError), sigterm=True,
                     newline=True, interrupted="; the workers are stopped and nothing was "
                                               f"written to {args.out}") as status:
        try:
            cfg = load_config(args.config)
            given = {k: f"{flag} {' '.join(map(str, v)) if isinstance(v, list) else v}"
                     for k, flag, v in (("seeds", "--seeds", args.seeds),
                                        ("controllers", "--controllers", args.controllers),
                                        ("processes", "--processes", args.processes),
                                        ("agent_evaluation", "--test-roads",
                                         args.test_roads))
                     if v is not None}
            if args.agent:  # "agent PATH: ..." (a bad bundle), "agents[k]..."
                given["agent"] = "--agent"
                given["agents"] = " ".join(f"--agent {a}" for a in args.agent)
            if args.controller:
                given["controllers"] = " ".join(
                    [given.get("controllers", "")] + [f"--controller {c}"
                                                      for c in args.controller]).strip()
            if given or args.no_frequency or args.no_agent_evaluation:
                try:
                    cfg = apply_overrides(cfg, seeds=args.seeds, controllers=args.controllers,
                                          processes=args.processes,
                                          agents=list(zip(args.agent, names, strict=True)),
                                          no_frequency=args.no_frequency,
                                          test_roads=args.test_roads,
                                          no_agent_evaluation=args.no_agent_evaluation,
                                          factories=args.controller)
                except ConfigError as exc:
                    raise ConfigError(blame_option(str(exc), str(cfg.source), given)) from None
            if args.test_roads is not None and not cfg.agents:
                raise ConfigError(f"--test-roads {args.test_roads}: no agent to evaluate "
                                  "(give --agent BUNDLE or the configuration's agents)")
            from ces_env.common.numba_cache import compile_notice
            from ces_env.env.shell import shell_step
            from ces_env.physics.system import default_step_kernel

            compile_notice("ces-bench", (default_step_kernel("dynamic"),
                                         default_step_kernel("map"), shell_step),
                           COMPILE_MINUTES)
            with report_dir_lock(args.out):
                result = run_and_write(
                    cfg, args.out, overwrite=args.overwrite, progress=args.progress,
                    argv=["ces-bench", *(sys.argv[1:] if argv is None else argv)],
                    executor=executor, run_timeout_s=args.run_timeout)
        finally:
            if executor is not None:
                executor.close()
    if status.code is not None:
        return status.code
    scen = result.config.scenarios
    print(f"{result.config.title}  ->  {args.out}/index.html")
    print(f"{len(result.controller_names)} controllers + passive sweep "
          f"{', '.join(f'{i:g}' for i in result.config.sweep_currents_a)} A on "
          f"{len(scen)} scenarios ({', '.join(s.name for s in scen)}); "
          f"{len(result.rows)} runs")
    print(result.summary_text())
    bad = [r for r in result.rows if r["status"] != "ok"]
    for r in bad:
        print(f"  not ok: {r['controller']} | {r['scenario']} | seed {r['seed']}: "
              f"{r['status']}")
    for n, e in result.frequency_errors.items():
        print(f"  variance gain {n} failed: {e.splitlines()[0]}")
    ev = result.agent_evaluation
    if ev:
        from controllers.evaluation_text import format_evaluation

        for label, e in ev["agents"].items():
            print(f"\nagent evaluation of {label} on reserved test roads"
                  + ("" if ev["claim"] else f" (only {ev['test_roads']} per scenario, "
                     f"fewer than {ev['claim_test_roads']}: no claim)") + ":")
            print(format_evaluation(e) if "agent" in e else
                  f"  {e.get('skipped') or 'not evaluated: ' + e['error']}")
    for f in result.evaluation_failures:
        print(f"  not ok (agent evaluation): {f['controller']} | {f['scenario']} | seed "
              f"{f['seed']}: {str(f['error']).splitlines()[0]}")
    w = result.meta["wall_s"]
    print(f"wall time {time.perf_counter() - t0:.1f} s (runs {w['runs']:.1f} s, variance "
          f"gain {w['frequency']:.1f} s"
          + (f", agent evaluation {w['agent_evaluation']:.1f} s" if ev else "") + ")")
    return 1 if result.failures or result.evaluation_failures else 0


#: Options of ``ces-bench`` that a frozen suite does not take: (attribute, option, what
#: the suite fixes instead).
SUITE_REFUSED = (("config", "--config", "the scenarios are the suite's"),
                 ("seeds", "--seeds", "the roads are the suite's (--split development for "
                                      "the public ones)"),
                 ("test_roads", "--test-roads", "the suite has no agent evaluation section"),
                 ("no_agent_evaluation", "--no-agent-evaluation",
                  "the suite has no agent evaluation section"),
                 ("no_frequency", "--no-frequency", "the suite has no variance gain"))


def suite_main(args: argparse.Namespace, argv: list[str] | None) -> int:
    """``ces-bench --suite NAME [--split held-out|development] [--controllers NAME ...]
    [--controller REF ...] [--agent BUNDLE ...] [--out DIR] [--overwrite] ...``.

    Runs the frozen suite (:mod:`controllers.report.suite`) on the shipped laws (the
    tuned :func:`controllers.default_laws`, or ``--controllers``), the third parties'
    controllers (``--controller``: an entry point of ``ces_env.controllers`` or
    ``module:attr``) and the agent bundles (``--agent``), with the passive sweep, and
    writes the report directory with ``leaderboard.md`` and ``leaderboard.json``; prints
    the leaderboard.  Exit statuses as :func:`main`: 0 written, 1 written with failed
    runs, 2 bad input (an unknown suite names the known ones; an option the suite fixes,
    such as ``--seeds``, is refused), 130 / 143 interrupted (nothing written).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of :func:`main`.
    argv : list of str or None
        The arguments as given (recorded in the leaderboard).

    Returns
    -------
    int
        The exit status.
    """
    from controllers.report import ConfigError, ReportExistsError
    from controllers.report.directory import report_dir_lock
    from controllers.report.suite import (
        known_suites,
        leaderboard_markdown,
        load_suite,
        run_suite,
        write_suite,
    )

    for attr, option, why in SUITE_REFUSED:
        if getattr(args, attr) not in (None, False):
            print(f"ces-bench: {option} cannot be combined with --suite {args.suite}: {why} "
                  "(a suite is frozen)", file=sys.stderr)
            return 2
    if args.suite not in known_suites():
        print(f"ces-bench: --suite {args.suite!r}: unknown suite; known suites: "
              f"{', '.join(known_suites())}", file=sys.stderr)
        return 2
    if len(args.agent_name) > len(args.agent):
        print("ces-bench: more --agent-name than --agent", file=sys.stderr)
        return 2
    if args.executor != "local" or args.address is not None:
        print("ces-bench: --suite runs on local worker processes (--processes N); "
              "--executor ray is not supported with it yet", file=sys.stderr)
        return 2
    if args.run_timeout is not None and not (args.run_timeout > 0
                                             and args.run_timeout < float("inf")):
        print(f"ces-bench: --run-timeout {args.run_timeout:g}: allowed: a number of "
              "seconds > 0", file=sys.stderr)
        return 2
    split = args.split or "held-out"
    out = args.out or f"results/suite-{args.suite}" + (
        "" if split == "held-out" else f"-{split}")
    problem = out_dir_problem(out, args.overwrite)
    if problem:
        print(f"ces-bench: {problem}", file=sys.stderr)
        return 2
    names = args.agent_name + [None] * (len(args.agent) - len(args.agent_name))
    t0 = time.perf_counter()
    with exit_status("ces-bench", bad_input=(ConfigError, ReportExistsError), sigterm=True,
                     newline=True, interrupted="; the workers are stopped and nothing was "
                                               f"written to {out}") as status:
        suite = load_suite(args.suite)
        from ces_env.common.numba_cache import compile_notice
        from ces_env.env.shell import shell_step
        from ces_env.physics.system import default_step_kernel

        compile_notice("ces-bench", (default_step_kernel("dynamic"), default_step_kernel("map"),
                                     shell_step), COMPILE_MINUTES)
        with report_dir_lock(out):
            from controllers.report.directory import check_out_dir

            check_out_dir(out, args.overwrite)
            result = run_suite(
                suite, split, controllers=args.controllers, factories=args.controller,
                agents=list(zip(args.agent, names, strict=True)), processes=args.processes,
                progress=args.progress,
                argv=["ces-bench", *(sys.argv[1:] if argv is None else argv)],
                run_timeout_s=args.run_timeout)
            write_suite(result, out, overwrite=args.overwrite)
    if status.code is not None:
        return status.code
    print(leaderboard_markdown(result.leaderboard))
    print(f"{out}/leaderboard.md, {out}/leaderboard.json, {out}/index.html")
    bad = [r for r in result.bench.rows if r["status"] != "ok"]
    for r in bad:
        print(f"  not ok: {r['controller']} | {r['scenario']} | seed {r['seed']}: "
              f"{r['status']}")
    print(f"wall time {time.perf_counter() - t0:.1f} s ({len(result.bench.rows)} runs)")
    return 1 if result.bench.failures else 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
