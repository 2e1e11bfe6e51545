"""ROS2 against ROS34PW2 on the quarter car in closed loop: accuracy, counts and cost.

Run:  PYTHONPATH=. .venv/bin/python benchmarks/method_cost.py [--fidelity dynamic,map]
          [--method ros2,ros3] [--velocity-scale 0.1,natural] [--cars 16] [--rounds 5]
          [--periods 300] [--road-class C]

For each fidelity, one closed-loop run of the benchmark quarter car on an ISO 8608 class
C road at 20 m/s (seed 0, from 10 m, past the 5 m fade-in; 1 ms control period) under a
continuous body-velocity law ``i = clip(0.95 + 8 v_s, 0.3, 1.6)`` [A] (computed from each
run's own state every period, so an integration error feeds back as it does under a
controller), integrated:

* by ``solve_ivp(Radau, rtol=1e-8, atol=1e-11 x state scale)`` restarted every period on
  the system's own right-hand side (the truth; ``--radau-rtol``);
* by each integrator of ``--method`` (``SystemNumerics.method``, docs/model.md §12) at
  each tolerance of a grid (``rtol = atol``), on a serial batch of ``--cars`` identical
  cars so that the kernel's time per car-step is measured with little Python around it.

Accuracy of a run: the largest NRMSE (relative to the truth's range) of body
acceleration, suspension deflection and damper force at the period ends.  Counts per
period and car: accepted and rejected substeps, Jacobians, LU factorisations of W.  Cost:
the kernel's CPU time per car-step (``time.process_time`` around each serial step, so that
other processes on a loaded machine count less than in wall time), best of ``--rounds``
rounds in which every configuration runs once (interleaved, so that the machine's load
hits them alike).  Then
the ratio at matched accuracy: for the default tolerance of ROS2 and a few tighter ones,
the loosest ROS34PW2 tolerance of the grid that is at least as accurate, and its cost
over ROS2's.  ``--velocity-scale 0.1,natural`` also runs every method with the
poppet velocities' natural error scales (``Numerics.poppet_velocity_scale_m_s=None``,
docs/speed.md; ``dynamic`` only, the others have no poppets) and matches each against
ROS2 with the default 0.1 m/s.  Figures, not assertions: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from ces_env.physics.layout import (
    F_CMD,
    F_T,
    I_ACCEPTED,
    I_FACTORIZATIONS,
    I_JACOBIANS,
    I_REJECTED,
    O_AS,
    O_DEFL,
    O_FD,
)
from ces_env.physics.system import QuarterCarSystem, SystemNumerics
from ces_env.physics.valve import ValveParams
from ces_env.roads import iso8608_road

#: The tolerance grid (rtol = atol) of each method; ROS2's default is 3e-3 (``dynamic``)
#: and 1e-3 (``map``).
TOLS = (3e-2, 2e-2, 1e-2, 7e-3, 5e-3, 4e-3, 3e-3, 2e-3, 1e-3, 7e-4, 5e-4, 3e-4, 2e-4, 1e-4,
        5e-5, 3e-5, 1e-5)
#: ROS2 tolerances whose matched ROS34PW2 point is printed (the default first).
MATCH = {"dynamic": (3e-3, 1e-3, 3e-4, 1e-4), "map": (1e-3, 3e-4, 1e-4, 3e-5),
         "linear": (1e-3, 3e-4, 1e-4, 3e-5)}
OUTPUTS = {"a_s": O_AS, "deflection": O_DEFL, "f_d": O_FD}
START_M = 10.0


def law(v_s: np.ndarray) -> np.ndarray:
    """The closed-loop command [A] from the body velocity [m/s]."""
    return np.clip(0.95 + 8.0 * v_s, 0.3, 1.6)


#: The road class (``--road-class``).
ROAD = {"class": "C"}


def make(fid: str, n: int, method: str | None = None, tol: float | None = None,
         scale: str = "0.1") -> QuarterCarSystem:
    num = SystemNumerics(method=method, rtol=tol, atol=tol)
    valve = ValveParams()
    if scale != "0.1":  # the poppet velocities' error scale (natural: None)
        valve = replace(valve, numerics=replace(
            valve.numerics, poppet_velocity_scale_m_s=None if scale == "natural"
            else float(scale)))
    s = QuarterCarSystem(fidelity=fid, n_envs=n, numerics=num, valve=valve, parallel=False)
    road = iso8608_road(ROAD["class"], length_m=60.0, fade_in_m=5.0, rng=np.random.default_rng(0))
    s.set_roads([road.heights_m] * n, road.start_m, road.dx_m)
    for j in range(n):
        s.reset(j, 0.95, 20.0, distance_m=START_M)
    return s


def run(s: QuarterCarSystem, periods: int) -> tuple[np.ndarray, float, np.ndarray]:
    """(car 0's outputs (periods, 3), kernel seconds per car-step, counts per period)."""
    cols = [I_ACCEPTED, I_REJECTED, I_JACOBIANS, I_FACTORIZATIONS]
    c0 = s.ints[0, cols].copy()
    out = np.zeros((periods, len(OUTPUTS)))
    spent = 0.0
    idx = list(OUTPUTS.values())
    for k in range(periods):
        cmd = law(s.y[:, 1])
        t0 = time.process_time()
        s.step(cmd)
        spent += time.process_time() - t0
        out[k] = s.out[0, idx]
    return out, spent / (periods * s.n_envs), (s.ints[0, cols] - c0) / periods


def truth(fid: str, periods: int, rtol: float) -> np.ndarray:
    """Car 0's outputs of the Radau reference of the same closed loop."""
    s = make(fid, 1)
    y = s.y[0].copy()
    atol = rtol * 1e-3 * s.yscale
    out = np.zeros((periods, len(OUTPUTS)))
    idx = list(OUTPUTS.values())

    def f(t, yy):
        s.y[0] = yy
        s.envf[0, F_T] = t
        return s.derivatives(0)

    for k in range(periods):
        s.envf[0, F_CMD] = law(y[1:2])[0]
        sol = solve_ivp(f, (k * s.dt, (k + 1) * s.dt), y, method="Radau", rtol=rtol,
                        atol=atol, max_step=1e-3)
        if not sol.success:
            raise RuntimeError(f"Radau failed in period {k}: {sol.message}")
        y = sol.y[:, -1].copy()
        s.y[0] = y
        s.envf[0, F_T] = (k + 1) * s.dt
        s.derivatives(0)  # fills the outputs at the period end
        out[k] = s.out[0, idx]
    return out


def accuracy(out: np.ndarray, ref: np.ndarray) -> float:
    err = np.sqrt(np.mean((out - ref) ** 2, axis=0)) / np.ptp(ref, axis=0)
    return float(err.max())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="dynamic,map")
    ap.add_argument("--method", default="ros2,ros3")
    ap.add_argument("--cars", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--periods", type=int, default=300)
    ap.add_argument("--radau-rtol", type=float, default=1e-8)
    ap.add_argument("--road-class", default="C", help="ISO 8608 class of the road")
    ap.add_argument("--velocity-scale", default="0.1",
                    help="comma-separated poppet velocity scales [m/s] or 'natural' "
                         "(dynamic; default 0.1, the package's)")
    ap.add_argument("--tols", default=None,
                    help="comma-separated tolerances (default: the whole grid TOLS)")
    args = ap.parse_args(argv)
    ROAD["class"] = args.road_class
    methods = args.method.split(",")
    tols = TOLS if args.tols is None else tuple(float(t) for t in args.tols.split(","))
    for fid in args.fidelity.split(","):
        ref = truth(fid, args.periods, args.radau_rtol)
        scales = args.velocity_scale.split(",") if fid == "dynamic" else ["0.1"]
        configs = [(m, t, v) for v in scales for m in methods for t in tols]
        res = {}
        for c in configs:
            out, _, cnt = run(make(fid, 1, *c), args.periods)
            res[c] = [np.inf, accuracy(out, ref), cnt]
        for _ in range(args.rounds):
            for c in configs:
                _, sec, _ = run(make(fid, args.cars, *c), args.periods)
                res[c][0] = min(res[c][0], sec)
        probe = QuarterCarSystem(fidelity=fid, parallel=False)
        default = probe.rtol
        print(f"\n{fid}: closed loop on class {args.road_class} at 20 m/s, {args.periods} "
              f"periods of 1 ms (default: {probe.method}, tol {default:g}); accuracy = max "
              f"NRMSE of {', '.join(OUTPUTS)} against Radau rtol "
              f"{args.radau_rtol:g}; per period: accepted / rejected substeps, Jacobians, LU; "
              f"kernel CPU time per car-step (N = {args.cars}, serial, best of {args.rounds})")
        print(f"{'method':<7}{'v scale':>8}{'tol':>8}{'accuracy':>10}{'accepted':>10}"
              f"{'rejected':>10}{'J':>7}{'LU':>7}{'us':>8}")
        for m, t, v in configs:
            us, acc, cnt = res[m, t, v]
            mark = (" (default)" if t == default and m == probe.method and v == "0.1"
                    else "")
            print(f"{m:<7}{v:>8}{t:>8.0e}{acc:>10.2e}{cnt[0]:>10.2f}{cnt[1]:>10.2f}"
                  f"{cnt[2]:>7.2f}{cnt[3]:>7.2f}{us * 1e6:>8.2f}{mark}")
        if ("ros2", "0.1") not in {(m, v) for m, _, v in configs}:
            continue
        print(f"matched accuracy ({fid}): the loosest tolerance of each other method and "
              "scale at least as accurate as ros2 with the 0.1 m/s scale")
        for t in (t for t in MATCH[fid] if ("ros2", t, "0.1") in res):
            us2, acc2, cnt2 = res["ros2", t, "0.1"]
            for m, v in dict.fromkeys((m, v) for m, _, v in configs):
                if (m, v) == ("ros2", "0.1"):
                    continue
                ok = [t3 for t3 in tols if res[m, t3, v][1] <= acc2]
                if not ok:
                    print(f"  ros2 {t:.0e} ({acc2:.2e}): no {m} {v} tolerance as accurate")
                    continue
                t3 = max(ok)
                us3, acc3, cnt3 = res[m, t3, v]
                print(f"  ros2 0.1 {t:.0e}: {acc2:.2e}, {cnt2[0] + cnt2[1]:.2f} substeps, "
                      f"{us2 * 1e6:.2f} us | {m} {v} {t3:.0e}: {acc3:.2e}, "
                      f"{cnt3[0] + cnt3[1]:.2f} substeps, {us3 * 1e6:.2f} us | "
                      f"ratio {us3 / us2:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
