"""Compare every law on one scenario: ``python -m controllers.compare``.

Prints the mean over seeds of the Wk-weighted body acceleration, the dynamic tyre load
ratio, the deflection RMS and the RMS current for each law of
:func:`controllers.default_laws` (and the best constant current when asked), on
:data:`controllers.harness.DEFAULT_SCENARIO` by default (dynamic valve, ISO 8608 class C
road at 20 m/s, 10 s, the first second left out).  Imports the package's public API and
the fidelity and mode names it offers (:data:`ces_env.physics.damper.FIDELITIES`,
:data:`controllers.base.MODES`).
"""

from __future__ import annotations

import argparse

from ces_env.physics.damper import FIDELITIES
from controllers import PassiveConstant, default_laws
from controllers.base import MODES
from controllers.harness import Scenario, best_constant_current, evaluate


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, or 1 when a run failed.
    """
    p = argparse.ArgumentParser(prog="python -m controllers.compare", description=__doc__)
    p.add_argument("--fidelity", default="dynamic", choices=FIDELITIES)
    p.add_argument("--road-class", default="C")
    p.add_argument("--speed", type=float, default=20.0, help="m/s")
    p.add_argument("--duration", type=float, default=10.0, help="s")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--mode", default="oracle", choices=MODES)
    p.add_argument("--processes", type=int, default=1)
    p.add_argument("--best-constant", action="store_true",
                   help="also search the constant current with the lowest a_wk")
    p.add_argument("--csv", default=None, help="write the tidy table here")
    a = p.parse_args(argv)
    sc = Scenario(name=f"{a.road_class}-{a.speed:g}mps", fidelity=a.fidelity,
                  duration_s=a.duration,
                  road={"kind": "iso8608", "road_class": a.road_class, "speed_m_s": a.speed})
    laws = default_laws(a.mode)
    if a.best_constant:
        best, _ = best_constant_current(sc, a.seeds, processes=a.processes)
        laws.insert(2, PassiveConstant(best, name=f"passive_best_{best:.1f}A"))
    res = evaluate(laws, sc, a.seeds, processes=a.processes, progress=True, keep_series=False)
    print(res.table.format(("awk_rms_m_s2", "tyre_load_rms_ratio", "travel_dynamic_rms_m",
                            "ride_height_change_m", "travel_bump_usage", "current_rms_a")))
    for f in res.failures:
        print(f"FAILED {f.controller} | {f.scenario} | seed {f.seed}: {f.error}")
    if a.csv:
        res.table.to_csv(a.csv)
    return 1 if res.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
