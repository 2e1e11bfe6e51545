"""Issue 25's full-car goals, measured on reserved test roads.

Run:  PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/full_car_goal.py [--roads N]
      [--fidelity map] [--json FILE] [--agent BUNDLE [--ride-only]]

1. Ride: ISO 8608 class C two-track roads at 20 m/s, 10 s each (the first 1 s left out),
   on N reserved test roads (seeds 40000 + j, ``controllers.protocol.reserved_test_seeds``;
   default 20), corners at the ``map`` fidelity (the dynamic full car costs about 19x
   the quarter car per step).  The modal sky-hook (``controllers.full_car.ModalSkyhook``,
   gains the modal critical damping, not tuned) against the best constant current of a
   sweep over the valve's map currents (0.3-1.6 A in 0.1 A steps) on the same roads, best
   per metric (the strictest yardstick): Wk heave r.m.s. at the driver's seat and at the
   centre of gravity, and roll comfort (We-weighted roll acceleration r.m.s.); each with
   its paired 95 % bootstrap interval (``controllers.protocol.paired_ratio_ci``).  Goal:
   the modal sky-hook below the best constant on Wk heave and on roll comfort (the
   interval's upper end below 0).
2. Handling: the ISO 7401-style step steer (4 m/s^2 at 80 km/h, 0.3 s ramp;
   ``ces_env.roads.manoeuvres.step_steer``) on a flat road: peak roll rate of the
   handling law (``HandlingSkyhook``) against the softest setting (0.3 A at all corners).
   Deterministic (one run each: no road, no interval).  Goal: lower with the handling law.

Beside the ride goal it prints what the comfort costs in road holding: the RMS dynamic
tyre load (mean of the four corners' ratios to their static loads) against the
tyre-load-best constant and against the seat-comfort-best one (no goal of its own).

3. The clipped LQR (``controllers.full_car_lqr.FullCarClippedLQR``, its default weights
   tuned on training roads by ``benchmarks/full_car_lqr_tune.py``, none of them a test
   road) on the same roads, no goal of its own: against the best constant per metric and
   against the modal sky-hook (paired 95 % intervals), on seat and CG Wk heave, We roll
   and the tyre load; and its row in the step-steer table.

With ``--agent BUNDLE`` (a ``ces-train`` bundle trained on the full car, played by
``controllers.full_car_agent.FullCarAgentLaw``: its own sensors read off the harness's
cars, deciding every 5 ms and holding its currents over the 1 ms periods) the agent runs
on the same roads beside the sky-hook, and a table gives it against the best constant
(per metric) and against the modal sky-hook, each with its paired 95 % interval and the
number of roads; ``--ride-only`` skips the step steer.

Prints the tables and whether each goal is met; ``--json`` writes the figures.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from controllers.full_car import HandlingSkyhook, ModalSkyhook, PassiveConstantFullCar
from controllers.full_car_agent import load_full_car_agent
from controllers.full_car_eval import (
    FullCarScenario,
    best_constant,
    evaluate_full_car,
    paired_change,
    run_law,
)
from controllers.full_car_lqr import FullCarClippedLQR
from controllers.protocol import reserved_test_seeds

RIDE_METRICS = {"wk_heave_seat_m_s2": "Wk heave at the driver's seat [m/s^2]",
                "wk_heave_cg_m_s2": "Wk heave at the CG [m/s^2]",
                "we_roll_rad_s2": "roll comfort, We roll acceleration [rad/s^2]"}

#: Further metrics of the agent's table: what its reward's comfort term scores (the
#: vibration total value at the seat), pitch, and the road holding.
AGENT_METRICS = {"vtv_seat_m_s2": "vibration total value at the seat [m/s^2]",
                 "we_pitch_rad_s2": "We pitch acceleration [rad/s^2]",
                 "tyre_load_rms_ratio_mean": "RMS dynamic tyre load / F0 (mean of corners)"}


def main(argv: list[str] | None = None) -> int:
    """Measure and print the goals.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments.

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roads", type=int, default=20, help="reserved test roads (10-20)")
    ap.add_argument("--fidelity", default="map", choices=("dynamic", "map", "linear"))
    ap.add_argument("--json", default=None, help="write the figures here")
    ap.add_argument("--agent", default=None, metavar="BUNDLE",
                    help="also play this full-car agent bundle on the ride roads")
    ap.add_argument("--ride-only", action="store_true", help="skip the step steer")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    seeds = reserved_test_seeds(args.roads)
    ride = FullCarScenario("C-20mps", road_class="C", speed_m_s=20.0, duration_s=10.0,
                           discard_s=1.0, fidelity=args.fidelity)
    sweep = [round(0.3 + 0.1 * k, 2) for k in range(14)]
    law = ModalSkyhook()
    lqr = FullCarClippedLQR()
    laws = [law, lqr] + ([load_full_car_agent(args.agent)] if args.agent else [])
    rows, _ = evaluate_full_car(laws, [ride], seeds, sweep_currents_a=sweep,
                                progress=lambda s: print("  " + s, flush=True))
    out: dict = {"fidelity": args.fidelity, "roads": seeds, "sweep_currents_a": sweep,
                 "modal_skyhook_gains": law.describe(), "lqr_weights": lqr.describe(),
                 "ride": {}}
    print(f"\nclass C, 20 m/s, {len(seeds)} reserved test roads (seeds {seeds[0]}-"
          f"{seeds[-1]}), {args.fidelity} fidelity; modal sky-hook gains "
          f"c_h {law.gains[0]:.0f} N s/m, c_p {law.gains[1]:.0f}, c_r {law.gains[2]:.0f} "
          "N m s/rad")
    print(f"{'metric':48s} {'modal SH':>9s} {'best const':>14s} {'change [95 % CI]':>24s}")
    for metric, label in RIDE_METRICS.items():
        best, _ = best_constant(rows, ride.name, metric)
        pc = paired_change(rows, ride.name, law.name, best, metric)
        met = pc["high"] < 0.0
        out["ride"][metric] = {**pc, "best_constant": best, "met": bool(met)}
        print(f"{label:48s} {pc['law_mean']:9.4f} {pc['reference_mean']:7.4f} "
              f"({best[8:-1]} A) {100 * pc['change']:+6.1f} % [{100 * pc['low']:+.1f}, "
              f"{100 * pc['high']:+.1f}]  {'met' if met else 'NOT met'}")
    # reported beside the goal (no goal of its own): what the comfort costs in road holding,
    # against the tyre-load-best constant and against the seat-comfort-best one
    comfort_best, _ = best_constant(rows, ride.name, "wk_heave_seat_m_s2")
    tyre_best, _ = best_constant(rows, ride.name, "tyre_load_rms_ratio_mean")
    out["tyre_load"] = {}
    for label, ref in (("the tyre-load-best constant", tyre_best),
                       ("the seat-comfort-best constant", comfort_best)):
        pc = paired_change(rows, ride.name, law.name, ref, "tyre_load_rms_ratio_mean")
        out["tyre_load"][ref] = pc
        print(f"{'RMS dynamic tyre load (mean of corners) vs ' + label:64s} "
              f"({ref[8:-1]} A) {100 * pc['change']:+6.1f} % [{100 * pc['low']:+.1f}, "
              f"{100 * pc['high']:+.1f}]  (reported, not a goal)")
    # the tuned clipped LQR on the same roads (no goal of its own)
    out["lqr"] = {}
    w = lqr.weights
    print(f"\nclipped LQR (weights w_c {w['comfort']:g}, w_rh {w['road_holding']:g}, "
          f"w_t {w['travel']:g}, w_f {w['force']:g}; tuned on training roads), same roads:")
    print(f"{'metric':48s} {'LQR':>9s} {'best const':>14s} {'vs best const [95 % CI]':>26s} "
          f"{'vs modal SH [95 % CI]':>24s}")
    for metric, label in {**RIDE_METRICS, "tyre_load_rms_ratio_mean":
                          "RMS dynamic tyre load / static [-]"}.items():
        best, _ = best_constant(rows, ride.name, metric)
        pb = paired_change(rows, ride.name, lqr.name, best, metric)
        ps = paired_change(rows, ride.name, lqr.name, law.name, metric)
        out["lqr"][metric] = {"vs_best_constant": {**pb, "best_constant": best},
                              "vs_modal_skyhook": ps}
        print(f"{label:48s} {pb['law_mean']:9.4f} {pb['reference_mean']:7.4f} "
              f"({best[8:-1]} A) {100 * pb['change']:+6.1f} % [{100 * pb['low']:+.1f}, "
              f"{100 * pb['high']:+.1f}] {100 * ps['change']:+6.1f} % "
              f"[{100 * ps['low']:+.1f}, {100 * ps['high']:+.1f}]")
    pc = paired_change(rows, ride.name, lqr.name, comfort_best, "tyre_load_rms_ratio_mean")
    out["lqr"]["tyre_load_vs_comfort_best"] = {**pc, "best_constant": comfort_best}
    print(f"{'RMS dynamic tyre load vs the seat-comfort-best constant':48s} "
          f"({comfort_best[8:-1]} A) {100 * pc['change']:+6.1f} % [{100 * pc['low']:+.1f}, "
          f"{100 * pc['high']:+.1f}]")
    if args.agent:
        out["agent"] = agent_table(rows, ride.name, laws[2], law.name)
    if not args.ride_only:
        out["step_steer"] = step_steer(args.fidelity)
    out["wall_s"] = time.perf_counter() - t0
    print(f"wall time {out['wall_s']:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1, default=float)
    return 0


def agent_table(rows: list, scenario: str, agent, skyhook: str) -> dict:
    """Print and return the agent against the best constant and the modal sky-hook.

    Parameters
    ----------
    rows : list of dict
        :func:`controllers.full_car_eval.evaluate_full_car`'s rows (the agent's among them).
    scenario : str
        The ride scenario's name.
    agent : FullCarAgentLaw
        The agent played.
    skyhook : str
        The modal sky-hook's name in ``rows``.

    Returns
    -------
    dict
        Per metric: ``vs_best_constant`` and ``vs_modal_skyhook``
        (:func:`controllers.full_car_eval.paired_change`, with ``best_constant``), and the
        agent's ``describe()``.
    """
    res: dict = {"agent": agent.describe(), "metrics": {}}
    print(f"\nagent {agent.name} ({agent.bundle.path}), decides every "
          f"{1e3 * agent.bundle.control_period_s:g} ms:")
    print(f"{'metric':48s} {'agent':>9s} {'vs best constant [95 % CI]':>38s} "
          f"{'vs modal sky-hook [95 % CI]':>30s} {'roads':>5s}")
    for metric, label in {**RIDE_METRICS, **AGENT_METRICS}.items():
        best, _ = best_constant(rows, scenario, metric)
        vb = paired_change(rows, scenario, agent.name, best, metric)
        vs = paired_change(rows, scenario, agent.name, skyhook, metric)
        res["metrics"][metric] = {"vs_best_constant": {**vb, "best_constant": best},
                                  "vs_modal_skyhook": vs}
        print(f"{label:48s} {vb['law_mean']:9.4f} {vb['reference_mean']:7.4f} "
              f"({best[8:-1]} A) {100 * vb['change']:+6.1f} % [{100 * vb['low']:+.1f}, "
              f"{100 * vb['high']:+.1f}] {vs['reference_mean']:7.4f} "
              f"{100 * vs['change']:+6.1f} % [{100 * vs['low']:+.1f}, "
              f"{100 * vs['high']:+.1f}] {vb['n_roads']:5d}")
    mean_i = float(np.mean([r["current_mean_a"] for r in rows
                            if r["scenario"] == scenario and r["law"] == agent.name]))
    res["current_mean_a"] = mean_i
    print(f"agent mean current {mean_i:.3f} A")
    return res


def step_steer(fidelity: str) -> dict:
    """Print and return the handling goal (the step steer, module docstring).

    Parameters
    ----------
    fidelity : str
        Corner valve model.

    Returns
    -------
    dict
        The four laws' metrics, the handling law's parameters and ``met``.
    """
    steer = FullCarScenario("step-steer", kind="manoeuvre", manoeuvre="step_steer",
                            fidelity=fidelity)
    soft = run_law(PassiveConstantFullCar(0.3), steer, keep_signals=False).metrics[0]
    hard = run_law(PassiveConstantFullCar(1.6), steer, keep_signals=False).metrics[0]
    hand_law = HandlingSkyhook()
    hand = run_law(hand_law, steer, keep_signals=False).metrics[0]
    sky = run_law(ModalSkyhook(), steer, keep_signals=False).metrics[0]
    lqr_steer = run_law(FullCarClippedLQR(), steer, keep_signals=False).metrics[0]
    key = "roll_rate_rad_s_peak"
    met = hand[key] < soft[key]
    res = {"softest_0.3A": soft, "hardest_1.6A": hard, "handling_skyhook": hand,
           "modal_skyhook": sky, "lqr": lqr_steer, "handling_law": hand_law.describe(),
           "met": bool(met)}
    print("\nstep steer 4 m/s^2 at 80 km/h (flat road, deterministic):")
    print(f"{'law':22s} {'peak roll rate [deg/s]':>23s} {'peak roll [deg]':>16s}")
    for name, mt in (("softest 0.3 A", soft), ("hardest 1.6 A", hard),
                     ("modal sky-hook", sky), ("clipped LQR", lqr_steer),
                     ("handling sky-hook", hand)):
        print(f"{name:22s} {np.degrees(mt[key]):23.2f} {np.degrees(mt['roll_rad_peak']):16.2f}")
    print(f"handling law vs softest: {100 * (hand[key] / soft[key] - 1):+.1f} % peak roll rate "
          f"({'met' if met else 'NOT met'})")
    return res


if __name__ == "__main__":
    raise SystemExit(main())
