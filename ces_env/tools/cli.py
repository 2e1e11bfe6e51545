"""Command-line entry points of the physics tools: ``ces-valve`` and ``ces-damper``.

Exit statuses and messages come from :class:`ces_env.common.cli.exit_status`: 0 done,
2 bad input or an existing output directory (without ``--overwrite``), 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM; handled as Ctrl-C is, finished files are complete).
``ces-bench`` (the controller report) lives in :mod:`controllers.report.cli`.  May import
the tools (lazily, after the arguments are read) and :mod:`ces_env.common`.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

from ces_env.common.cli import exit_status

#: What an interruption leaves behind (every file is written atomically).
_FILES_COMPLETE = "; finished files are complete, none is half-written"


def valve_main(argv: list[str] | None = None) -> int:
    """``ces-valve bench [--out DIR] [--variant coupled|standard] [--overwrite]``.

    Runs the virtual flow bench (:func:`ces_env.tools.flow_bench.run_default_bench`),
    writes its files to ``--out`` and prints the pressure-drop and step-response table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit status: 0 done, 2 an existing output directory (without ``--overwrite``),
        130 interrupted, 143 terminated (SIGTERM).
    """
    parser = argparse.ArgumentParser(
        prog="ces-valve", description="Virtual flow bench of the CES valve model."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("bench", help="saw-tooth p-Q bench, pilot bench, step response, map")
    b.add_argument("--out", default="results/valve-bench", help="output directory")
    b.add_argument("--variant", choices=("coupled", "standard"), default="coupled")
    b.add_argument("--overwrite", action="store_true",
                   help="replace the files of an existing output directory")
    args = parser.parse_args(argv)

    from ces_env.physics.valve import ValveParams
    from ces_env.tools.flow_bench import run_default_bench

    t0 = time.perf_counter()
    with exit_status("ces-valve", bad_input=(FileExistsError,), sigterm=True,
                     interrupted=_FILES_COMPLETE) as status:
        s = run_default_bench(args.out, ValveParams(variant=args.variant),
                              overwrite=args.overwrite)
    if status.code is not None:
        return status.code
    cur = s["currents_a"]
    print(f"CES valve flow bench ({s['variant']} flow model)  ->  {s['out_dir']}")
    print("current [A]         " + "".join(f"{c:>8.2f}" for c in cur))
    for key, label in (("dp_bar_at_10_lpm", "dp @ 10 L/min [bar]"),
                       ("dp_bar_at_40_lpm", "dp @ 40 L/min [bar]"),
                       ("standard_dp_bar_at_10_lpm", "standard @ 10 L/min"),
                       ("pilot_dp_bar_at_1.5_lpm", "pilot @ 1.5 L/min")):
        print(f"{label:<20}" + "".join(f"{v:>8.1f}" for v in s[key]))
    print(f"step 0.3->1.6 A at 10 L/min: t63 {s['step_up_t63_ms']} ms, t90 "
          f"{s['step_up_t90_ms']} ms, settling (2%) {s['step_up_settling_ms']} ms, "
          f"overshoot {100 * s['step_up_overshoot']:.0f} %")
    print(f"step 1.6->0.3 A at 10 L/min: t63 {s['step_down_t63_ms']} ms")
    print(f"cavitation: {'yes' if s['cavitation'] else 'no'};  wall time "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def damper_main(argv: list[str] | None = None) -> int:
    """``ces-damper dyno [--out DIR] [--fidelity F] [--currents ...] [--velocities ...]``.

    Runs the virtual damper dyno (:mod:`ces_env.tools.dyno`), writes CSV, PNG and
    ``summary.json`` to ``--out`` and prints the peak-velocity table.  Exit status 2 on
    bad input or an existing output directory (without ``--overwrite``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit status: 0 done, 2 bad input or an existing output directory, 130
        interrupted, 143 terminated (SIGTERM).
    """
    from ces_env.tools.dyno import (
        DEFAULT_AMPLITUDE_M,
        DEFAULT_CURRENTS_A,
        DEFAULT_VELOCITIES_M_S,
    )

    parser = argparse.ArgumentParser(
        prog="ces-damper", description="Virtual dyno of the CES triple-tube damper."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dyno", help="sinusoidal strokes: F-x and F-v loops, peak F-v curve")
    d.add_argument("--out", default="results/damper-dyno", help="output directory")
    d.add_argument("--fidelity", choices=("dynamic", "map", "linear"), default="dynamic")
    d.add_argument("--currents", type=float, nargs="+", default=list(DEFAULT_CURRENTS_A),
                   metavar="A", help="solenoid currents [A]")
    d.add_argument("--velocities", type=float, nargs="+",
                   default=list(DEFAULT_VELOCITIES_M_S), metavar="M_S",
                   help="peak stroke velocities [m/s]")
    d.add_argument("--amplitude-mm", type=float, default=DEFAULT_AMPLITUDE_M * 1e3,
                   help="stroke amplitude [mm]")
    d.add_argument("--settle-cycles", type=int, default=1,
                   help="cycles run before the recorded one")
    d.add_argument("--overwrite", action="store_true",
                   help="replace the files of an existing output directory")
    args = parser.parse_args(argv)

    from ces_env.physics.valve import ModelValidityWarning
    from ces_env.tools.dyno import run_default_dyno

    t0 = time.perf_counter()
    with exit_status("ces-damper", bad_input=(FileExistsError, ValueError), sigterm=True,
                     interrupted=_FILES_COMPLETE) as status, warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelValidityWarning)  # printed below, once
        res = run_default_dyno(args.out, overwrite=args.overwrite,
                               velocities_m_s=args.velocities, currents_a=args.currents,
                               fidelity=args.fidelity, amplitude_m=args.amplitude_mm * 1e-3,
                               settle_cycles=args.settle_cycles)
    if status.code is not None:
        return status.code
    print(f"CES damper dyno ({res.fidelity} fidelity, stroke +-{res.amplitude_m * 1e3:g} mm, "
          f"{res.settle_cycles} settling cycle(s))  ->  {args.out}")
    print(res.table())
    print(f"force > 0 resists extension; gas force {res.gas_force_at_peak_n:.0f} N included;"
          f"  wall time {time.perf_counter() - t0:.1f} s")
    for reason in res.validity:  # also in summary.json ("validity")
        print(f"ces-damper: warning: {reason}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(valve_main())
