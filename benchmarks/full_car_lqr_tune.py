"""Tune the full-car clipped LQR's weights on training roads (issue 25).

Run:  PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/full_car_lqr_tune.py
      [--roads 8] [--out controllers/data/full_car_lqr_weights.json]

What it does (every figure on *training* roads only: seeds ``TRAIN_ROAD_SEED_BASE + j``,
``j < roads``, of :mod:`controllers.protocol`, disjoint from the reserved test roads
40000 + j that ``benchmarks/full_car_goal.py`` makes its claims on):

1. Roads: ISO 8608 class C two-track roads at 20 m/s, 10 s each with the first second left
   out, corners at the ``map`` fidelity, oracle measurements, 1 ms control period (the
   goal benchmark's scenario, on other roads).
2. References: a constant-current sweep (0.3-1.6 A in 0.1 A steps) on the same roads; the
   best constant of seat Wk heave (``wk_ref``; its tyre load ``T_ref`` and its largest
   corner travel r.m.s. ``x_ref``) and the best constant of We roll (``roll_ref``).
3. Objective (minimised, means over the roads):
   ``J = C (1 + P max(0, T / T_ref - 1) + P max(0, x / x_ref - 1.1))`` with the comfort
   index ``C = (wk_seat / wk_ref + we_roll / roll_ref) / 2`` and ``P = 10`` (the quarter
   car's exterior penalty of :mod:`controllers.tune`): the best seat and roll comfort
   that costs no more road holding (tyre load r.m.s.) than the comfort-best passive
   damper, and no more than 10 % more travel.
4. Search over three log-weights with ``comfort_weight = 1`` (only ratios matter):
   ``log10 w_rh`` in {-3, -2, -1, 0, 1}, ``log10 w_t`` in {-2, -1, 0, 1}, ``log10 w_f``
   in {-1, 0, 1, 2, 3} (a 100-point grid), then a 3x3x3 grid at half the step around the
   grid's best (26 more points); the best point of both is chosen.  Deterministic: the
   same roads, the same points, the compiled kernels' arithmetic.

Prints every point (the weights, ``J``, its parts), the references, the modal sky-hook on
the same roads (context, not a selection input) and the chosen weights; ``--out`` writes
them, with the command, the roads and the grid, as the JSON the law's defaults
(:data:`controllers.full_car_lqr.TUNED_WEIGHTS`) are checked against
(``tests/test_full_car_laws.py``).  About 12 minutes on one core of the shared 2-core
development machine under ``nice``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from datetime import UTC, datetime

import numpy as np

from controllers.full_car import ModalSkyhook, PassiveConstantFullCar
from controllers.full_car_eval import FullCarScenario, run_law
from controllers.full_car_lqr import FullCarClippedLQR
from controllers.protocol import RESERVED_TEST_SEED_BASE, TRAIN_ROAD_SEED_BASE

METRICS = ("wk_heave_seat_m_s2", "we_roll_rad_s2", "tyre_load_rms_ratio_mean",
           "travel_rms_m_max", "current_mean_a")
SWEEP_A = tuple(round(0.3 + 0.1 * k, 2) for k in range(14))
GRID = {"road_holding": (-3.0, -2.0, -1.0, 0.0, 1.0), "travel": (-2.0, -1.0, 0.0, 1.0),
        "force": (-1.0, 0.0, 1.0, 2.0, 3.0)}
PENALTY = 10.0
TRAVEL_TOL = 0.1


def scenario() -> FullCarScenario:
    """The tuning scenario: class C, 20 m/s, 10 s, first 1 s left out, ``map`` corners.

    Returns
    -------
    FullCarScenario
    """
    return FullCarScenario("C-20mps", road_class="C", speed_m_s=20.0, duration_s=10.0,
                           discard_s=1.0, fidelity="map")


def training_seeds(n: int) -> list[int]:
    """The tuning roads: ``TRAIN_ROAD_SEED_BASE + j``, ``j < n``.

    Parameters
    ----------
    n : int
        Number of roads, in [1, 1000].

    Returns
    -------
    list of int
    """
    if not 1 <= int(n) <= 1000:
        raise ValueError(f"--roads = {n} is outside the allowed range [1, 1000]")
    seeds = [TRAIN_ROAD_SEED_BASE + j for j in range(int(n))]
    assert not set(seeds) & set(range(RESERVED_TEST_SEED_BASE, RESERVED_TEST_SEED_BASE
                                      + 10_000))
    return seeds


def _means(law, sc, seeds) -> dict[str, float]:
    run = run_law(law, sc, seeds, keep_signals=False)
    return {m: float(np.mean([r[m] for r in run.metrics])) for m in METRICS}


def objective(v: dict[str, float], ref: dict[str, float]) -> tuple[float, float]:
    """``J`` and the comfort index ``C`` of the module docstring.

    Parameters
    ----------
    v : dict
        Mean metrics of a candidate.
    ref : dict
        ``wk_ref``, ``roll_ref`` [m/s^2, rad/s^2], ``tyre_ref`` [-], ``travel_ref`` [m].

    Returns
    -------
    (float, float)
        ``J`` and ``C`` [-].
    """
    c = 0.5 * (v["wk_heave_seat_m_s2"] / ref["wk_ref"] + v["we_roll_rad_s2"] / ref["roll_ref"])
    pen = (PENALTY * max(0.0, v["tyre_load_rms_ratio_mean"] / ref["tyre_ref"] - 1.0)
           + PENALTY * max(0.0, v["travel_rms_m_max"] / ref["travel_ref"] - 1.0 - TRAVEL_TOL))
    return c * (1.0 + pen), c


def main(argv: list[str] | None = None) -> int:
    """Run the search and print it (module docstring).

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
    ap.add_argument("--roads", type=int, default=8, help="training roads (default 8)")
    ap.add_argument("--out", default=None, help="write the chosen weights (JSON) here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    sc, seeds = scenario(), training_seeds(args.roads)
    print(f"training roads {seeds[0]}-{seeds[-1]} ({len(seeds)}), class C, 20 m/s, 10 s, "
          "map corners", flush=True)
    sweep = {i: _means(PassiveConstantFullCar(i), sc, seeds) for i in SWEEP_A}
    for i, v in sweep.items():
        print(f"  passive {i:.1f} A: " + "  ".join(f"{m} {v[m]:.4f}" for m in METRICS[:4]),
              flush=True)
    i_wk = min(sweep, key=lambda i: sweep[i]["wk_heave_seat_m_s2"])
    i_roll = min(sweep, key=lambda i: sweep[i]["we_roll_rad_s2"])
    ref = {"wk_ref": sweep[i_wk]["wk_heave_seat_m_s2"],
           "roll_ref": sweep[i_roll]["we_roll_rad_s2"],
           "tyre_ref": sweep[i_wk]["tyre_load_rms_ratio_mean"],
           "travel_ref": sweep[i_wk]["travel_rms_m_max"],
           "wk_best_a": i_wk, "roll_best_a": i_roll}
    print(f"references: seat Wk {ref['wk_ref']:.4f} ({i_wk} A, tyre load {ref['tyre_ref']:.4f},"
          f" travel {ref['travel_ref']:.4f} m), We roll {ref['roll_ref']:.4f} ({i_roll} A)")
    sky = _means(ModalSkyhook(), sc, seeds)
    j_sky, c_sky = objective(sky, ref)
    print(f"modal sky-hook (context): J {j_sky:.4f}, C {c_sky:.4f}, " + "  ".join(
        f"{m} {sky[m]:.4f}" for m in METRICS), flush=True)
    points: list[dict] = []
    seen: set[tuple[float, float, float]] = set()

    def evaluate(lrh: float, lt: float, lf: float, stage: str) -> None:
        key = (round(lrh, 6), round(lt, 6), round(lf, 6))
        if key in seen:
            return
        seen.add(key)
        law = FullCarClippedLQR(comfort_weight=1.0, road_holding_weight=10.0 ** lrh,
                                travel_weight=10.0 ** lt, force_weight=10.0 ** lf)
        v = _means(law, sc, seeds)
        j, c = objective(v, ref)
        points.append({"stage": stage, "log10_road_holding": lrh, "log10_travel": lt,
                       "log10_force": lf, "J": j, "C": c, **v})
        print(f"  {stage:6s} log10 w_rh {lrh:+5.1f} w_t {lt:+5.1f} w_f {lf:+5.1f}: J {j:.4f}"
              f" C {c:.4f} seat Wk {v['wk_heave_seat_m_s2']:.4f} We roll "
              f"{v['we_roll_rad_s2']:.4f} tyre {v['tyre_load_rms_ratio_mean']:.4f} travel "
              f"{v['travel_rms_m_max']:.4f} i {v['current_mean_a']:.3f}", flush=True)

    for lrh, lt, lf in itertools.product(GRID["road_holding"], GRID["travel"], GRID["force"]):
        evaluate(lrh, lt, lf, "grid")
    best = min(points, key=lambda p: p["J"])
    for d in itertools.product((-0.5, 0.0, 0.5), repeat=3):
        evaluate(best["log10_road_holding"] + d[0], best["log10_travel"] + d[1],
                 best["log10_force"] + d[2], "refine")
    best = min(points, key=lambda p: p["J"])
    weights = {"comfort_weight": 1.0,
               "road_holding_weight": float(10.0 ** best["log10_road_holding"]),
               "travel_weight": float(10.0 ** best["log10_travel"]),
               "force_weight": float(10.0 ** best["log10_force"])}
    wall = time.perf_counter() - t0
    print("\nbest five:")
    for p in sorted(points, key=lambda p: p["J"])[:5]:
        print(f"  log10 w_rh {p['log10_road_holding']:+5.1f} w_t {p['log10_travel']:+5.1f} "
              f"w_f {p['log10_force']:+5.1f}: J {p['J']:.4f} C {p['C']:.4f}")
    print(f"chosen weights: {weights}  (J {best['J']:.4f}, C {best['C']:.4f}; "
          f"{len(points)} points, wall {wall:.0f} s)")
    if args.out:
        rec = {"format": "ces_env full-car LQR weights v1",
               "command": "PYTHONPATH=. nice -n 10 .venv/bin/python "
                          "benchmarks/full_car_lqr_tune.py"
                          + (f" --roads {args.roads}" if args.roads != 8 else "")
                          + f" --out {args.out}",
               "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
               "weights": weights, "scenario": {"road_class": "C", "speed_m_s": 20.0,
                                                "duration_s": 10.0, "discard_s": 1.0,
                                                "fidelity": "map"},
               "roads": seeds,
               "objective": {"definition": "J = C (1 + P max(0, T/T_ref - 1) + P max(0, "
                                           "x/x_ref - 1 - tol)), C = (wk_seat/wk_ref + "
                                           "we_roll/roll_ref)/2",
                             "P": PENALTY, "tol": TRAVEL_TOL, "references": ref,
                             "best": {k: best[k] for k in ("J", "C", *METRICS)}},
               "modal_skyhook": {"J": j_sky, "C": c_sky, **sky},
               "grid": {k: list(v) for k, v in GRID.items()}, "points": points,
               "wall_s": wall, "python": sys.version.split()[0]}
        with open(args.out, "w") as fh:
            json.dump(rec, fh, indent=1)
            fh.write("\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
