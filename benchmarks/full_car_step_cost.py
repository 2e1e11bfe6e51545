"""Cost of one control period of the full car against the quarter car, per fidelity.

Run:  PYTHONPATH=. .venv/bin/python benchmarks/full_car_step_cost.py [--steps N] [--rounds R]
          [--linear-algebra dense,block] [--couplings partitioned,monolithic]
          [--methods ros2,ros3]

One :class:`ces_env.physics.full_car_system.FullCarSystem` (four CES corners on the
default sedan) and one :class:`ces_env.physics.system.QuarterCarSystem` (the benchmark
quarter car) per fidelity, both on ISO 8608 class C at 20 m/s (the full car on two
independent tracks, the rear wheels a wheelbase behind), a 1 ms control period, the
current switched 0.3 <-> 1.2 A every 0.2 s (every corner alike), stepped through
``step`` in interleaved rounds so that the machine's load affects them alike; the best
round of each is reported, with the ratio full / quarter.  Goals (issue 25): ``dynamic``
at most 4x the quarter car's cost per step (four corners), ``map`` at most 3x.  The
ratio is the figure to read: the absolute microseconds depend on the machine and its
load.  ``--linear-algebra dense,block`` times both factorisations of ``W``
(``SystemNumerics.linear_algebra``, docs/model.md §12) side by side in the same rounds;
``--couplings`` the full car's partitioned and monolithic integrations (§14.1-14.2);
``--methods ros2,ros3`` the integrators (``SystemNumerics.method``), the quarter car and
the full car alike (ROS34PW2 with the partitioned coupling only).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ces_env.physics.full_car_system import FullCarSystem
from ces_env.physics.system import QuarterCarSystem, SystemNumerics
from ces_env.roads import iso8608_road

GOALS = {"dynamic": 4.0, "map": 3.0, "linear": None}


def _commands(steps: int) -> np.ndarray:
    k = np.arange(steps)
    return np.where((k // 200) % 2 == 0, 1.2, 0.3)


def _run_quarter(sys_q: QuarterCarSystem, cmds: np.ndarray) -> float:
    sys_q.reset(0, 0.8, 20.0, distance_m=0.0)
    buf = np.zeros(1)
    t0 = time.perf_counter()
    for c in cmds:
        buf[0] = c
        sys_q.step(buf)
    return (time.perf_counter() - t0) / cmds.size * 1e6


def _run_full(sys_f: FullCarSystem, cmds: np.ndarray, distance_m: float) -> float:
    sys_f.reset(0, 0.8, 20.0, distance_m=distance_m)
    buf = np.zeros(4)
    t0 = time.perf_counter()
    for c in cmds:
        buf[:] = c
        sys_f.step(buf)
    return (time.perf_counter() - t0) / cmds.size * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="control periods per round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--fidelities", default="dynamic,map,linear")
    ap.add_argument("--couplings", default="partitioned",
                    help="comma list of FullCarSystem couplings to compare side by side: "
                         "partitioned (the default), monolithic")
    ap.add_argument("--methods", default="default",
                    help="comma list of SystemNumerics.method settings to compare side by "
                         "side, for the quarter car and the full car alike: default, ros2, "
                         "ros3 (ros3: the partitioned coupling only)")
    ap.add_argument("--linear-algebra", default="default",
                    help="comma list of SystemNumerics.linear_algebra settings to compare "
                         "side by side: default (the measured choice), dense, block")
    args = ap.parse_args(argv)
    las = args.linear_algebra.split(",")
    for m in las:
        if m not in ("default", "dense", "block"):
            ap.error(f"--linear-algebra: {m!r} is not one of default, dense, block")
    couplings = args.couplings.split(",")
    for c in couplings:
        if c not in ("partitioned", "monolithic"):
            ap.error(f"--couplings: {c!r} is not one of partitioned, monolithic")
    methods = args.methods.split(",")
    for me in methods:
        if me not in ("default", "ros2", "ros3"):
            ap.error(f"--methods: {me!r} is not one of default, ros2, ros3")
    # (coupling, linear algebra, method); the monolithic full car has no ros3 kernels
    modes = [(c, m, me) for c in couplings for m in las for me in methods
             if not (c == "monolithic" and me == "ros3")]
    rng = np.random.default_rng(25)
    length = max(20.0 * args.steps * 1e-3 + 10.0, 50.0)
    left = iso8608_road("C", length_m=length, rng=rng, fade_in_m=5.0)
    right = iso8608_road("C", length_m=length, rng=rng, fade_in_m=5.0)
    cmds = _commands(args.steps)
    rows = []
    for fid in args.fidelities.split(","):
        quarters = {}  # one quarter car per linear algebra (the coupling is the full car's)
        systems = []
        for c, m, me in modes:
            num = SystemNumerics(linear_algebra=None if m == "default" else m,
                                 method=None if me == "default" else me)
            if (m, me) not in quarters:
                q = QuarterCarSystem(fidelity=fid, control_period_s=1e-3, numerics=num)
                q.set_roads([left.heights_m], left.start_m, left.dx_m)
                _run_quarter(q, cmds[:200])  # compile / warm up
                quarters[m, me] = q
            f = FullCarSystem(fidelity=fid, control_period_s=1e-3, numerics=num, coupling=c)
            f.set_road(0, left, right)
            _run_full(f, cmds[:200], f.car.wheelbase_m)
            systems.append(((c, m, me), f))
        best_q = {key: np.inf for key in quarters}
        best = {cm: np.inf for cm in modes}
        for _ in range(args.rounds):  # interleaved: the machine's load hits every mode alike
            for key, q in quarters.items():
                best_q[key] = min(best_q[key], _run_quarter(q, cmds))
            for cm, f in systems:
                # the rear wheels start on the road's first sample
                best[cm] = min(best[cm], _run_full(f, cmds, f.car.wheelbase_m))
        for cm, f in systems:
            q = quarters[cm[1], cm[2]]
            sub_q = q.substeps[0] / (args.rounds * args.steps + 200)
            # substeps per corner (the partitioned scheme counts its four corners')
            sub_f = f.ints[0, 2] / (args.rounds * args.steps + 200)
            if cm[0] == "partitioned":
                sub_f /= 4.0
            rows.append((fid, cm, best_q[cm[1], cm[2]], best[cm], sub_q, sub_f))
    print(f"class C, 20 m/s, 1 ms period, current 0.3/1.2 A every 0.2 s; best of "
          f"{args.rounds} rounds of {args.steps} steps")
    print(f"{'fidelity':<9}{'coupling':>12}{'LU':>8}{'method':>8}{'quarter us':>11}"
          f"{'full us':>9}{'ratio':>7}{'goal':>6}{'substeps q/f':>14}")
    for fid, (c, m, me), uq, uf, sq, sf in rows:
        goal = GOALS.get(fid)
        verdict = "" if goal is None else (f"{'<=' if uf / uq <= goal else '>'}{goal:g}x")
        print(f"{fid:<9}{c:>12}{m:>8}{me:>8}{uq:>11.1f}{uf:>9.1f}{uf / uq:>7.2f}{verdict:>6}"
              f"{sq:>7.2f}/{sf:<6.2f}")
    if len(modes) > 1:
        print("\nper step against the first setting (" + " ".join(modes[0]) + "):")
        base = {(fid, m): (uq, uf) for fid, m, uq, uf, _, _ in rows}
        for fid, (c, m, me), uq, uf, _, _ in rows:
            bq, bf = base[fid, modes[0]]
            print(f"{fid:<9}{c:>12}{m:>8}{me:>8}  quarter {uq / bq:5.2f}x  full "
                  f"{uf / bf:5.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
