"""Speed-up of the harness from 1 to N workers: local processes, and Ray with ``--ray``.

Run:  .venv/bin/python benchmarks/scale_speedup.py [--seeds 8] [--duration 10] [--ray]

The workload is four laws (passive softest, on-off skyhook, continuous groundhook,
clipped LQR) on an ISO 8608 class C road at 20 m/s, ``map`` fidelity, one episode per
(law, seed).  It is run in this process (1 worker, the default of ``evaluate``), then on
``--workers`` local worker processes (:class:`controllers.executors.LocalExecutor`); with
``--ray``, on a local Ray of ``--workers`` CPUs, once with one task at a time
(``cpus_per_task = workers``) and once with ``workers`` at a time, after a warm-up that
starts Ray's workers.  Every timing is the best of ``--repeat`` runs; the script also
checks that every engine gave the same table (the per-run ``wall_s`` aside).  It prints
figures, it asserts no timing.
"""

from __future__ import annotations

import argparse
import os
import time

from controllers import (
    ClippedLQR,
    GroundhookContinuous,
    LocalExecutor,
    PassiveConstant,
    Scenario,
    SkyhookOnOff,
    evaluate,
)


def laws() -> dict:
    """The four laws of the workload."""
    return {"passive_softest": PassiveConstant("softest"), "skyhook_onoff": SkyhookOnOff(),
            "groundhook": GroundhookContinuous(), "lqr": ClippedLQR()}


def rows(res) -> list[dict]:
    """The table without the per-run timing."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in res.table]


def best_of(repeat: int, run) -> tuple[float, list[dict]]:
    """Best wall time [s] of ``repeat`` calls of ``run()`` and the table of the last."""
    best, table = float("inf"), []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = run()
        best = min(best, time.perf_counter() - t0)
        table = rows(res)
    return best, table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="road seeds (groups)")
    ap.add_argument("--duration", type=float, default=10.0, help="episode length [s]")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2, help="runs per engine (best kept)")
    ap.add_argument("--ray", action="store_true", help="also time a local Ray")
    a = ap.parse_args(argv)
    sc = Scenario(name="C-20mps", fidelity="map", duration_s=a.duration, discard_s=1.0)
    seeds = list(range(a.seeds))
    n_runs = len(seeds) * len(laws())
    print(f"{n_runs} runs ({len(laws())} laws x {len(seeds)} seeds, {a.duration:g} s map "
          f"episodes); {os.cpu_count()} CPU(s); best of {a.repeat}; load average "
          f"{os.getloadavg()[0]:.2f} (other work on the machine slows the parallel runs)")
    evaluate(laws(), sc, seeds[:1], keep_series=False)  # warm-up: numba, valve maps
    t1, ref = best_of(a.repeat, lambda: evaluate(laws(), sc, seeds, keep_series=False))
    tn, tab = best_of(a.repeat, lambda: evaluate(laws(), sc, seeds, keep_series=False,
                                                 executor=LocalExecutor(a.workers)))
    print(f"local, 1 worker (this process): {t1:6.2f} s")
    print(f"local, {a.workers} worker processes:  {tn:6.2f} s   speed-up {t1 / tn:.2f}x"
          f"   same table: {tab == ref}")
    if a.ray:
        import ray

        from controllers import RayExecutor

        ray.init(num_cpus=a.workers, include_dashboard=False, log_to_driver=False)
        try:
            one = RayExecutor(cpus_per_task=a.workers)  # one task at a time
            many = RayExecutor()
            evaluate(laws(), sc, seeds[: a.workers], keep_series=False, executor=many)
            r1, tab1 = best_of(a.repeat, lambda: evaluate(laws(), sc, seeds,
                                                          keep_series=False, executor=one))
            rn, tabn = best_of(a.repeat, lambda: evaluate(laws(), sc, seeds,
                                                          keep_series=False, executor=many))
        finally:
            ray.shutdown()
        print(f"ray, 1 task at a time:          {r1:6.2f} s   same table: {tab1 == ref}")
        print(f"ray, {a.workers} tasks at a time:         {rn:6.2f} s   speed-up "
              f"{r1 / rn:.2f}x   same table: {tabn == ref}")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
