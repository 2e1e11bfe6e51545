"""Cost of one 1 ms valve step: compiled ROS2 path vs scipy Radau, at equal accuracy.

Run:  .venv/bin/python benchmarks/valve_step_cost.py [--method ros2,ros3]
          [--tolerances 5e-3,3e-3,3e-4,3e-5]

Both integrate the same problem: 40 control periods of 1 ms, a 0.3 -> 1.6 A current step
at 10 L/min (inputs held over each period, one integrator call per period, as a 1 kHz
controller drives the valve), from the settled 0.3 A state.

Method (kept fair to the reference):

* truth: ``simulate_reference`` (Radau) at rtol = atol_scale = 1e-10;
* accuracy of a run: the larger of its NRMSE of inlet pressure and of main-poppet lift
  against the truth (the two quantities of the issue's accuracy test);
* the Radau tolerance used for timing is the *loosest* of a fine grid (0.3 down to 1e-7,
  rtol = atol_scale) whose accuracy is at least as good as the fast path's; the next
  looser grid point (already less accurate than the fast path) is printed too, so that
  the bracket is visible;
* times are the best of several repetitions for both paths (the fast path: best of 7
  batches of 20 runs; Radau: best of 3 runs), after a warm-up run, so that neither pays
  for compilation or first-call overheads.

``--method ros2,ros3`` times each integrator of docs/model.md §12 (ROS2 and the
third-order ROS34PW2, ``ValveModel.simulate(method=...)``) at each tolerance, the rounds
of all of them interleaved (best of 7, so that the machine's load hits them alike), with
the integrator's counts per period (accepted and rejected substeps, Jacobians, LU
factorisations of W, from the kernel's own statistics), and then, for each ROS2
tolerance, the loosest ROS34PW2 tolerance of a finer grid that is at least as accurate
(the one a user would set): the cost ratio at matched accuracy.

Radau costs about 0.4 ms per period nearly independently of its tolerance here: each
period is a fresh ``solve_ivp`` call (step-size selection, a numerical Jacobian, the
Newton iterations of a 3-stage implicit method), with the right-hand side a compiled
function called from Python (about 1.5 us of a call, about 15 calls per period).
"""

import argparse
import time

import numpy as np

from ces_env.physics.valve import LPM, ValveModel
from ces_env.physics.valve.kernel import valve_run, valve_run_ros3
from ces_env.physics.valve.parameters import N_AUX, N_STATES

N_PERIODS = 40
RADAU_RTOLS = (0.3, 0.1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7)
#: The finer grid of ROS34PW2 tolerances searched for the one matching each ROS2 point.
MATCH_TOLS = (3e-2, 2e-2, 1e-2, 7e-3, 5e-3, 3e-3, 2e-3, 1e-3, 7e-4, 5e-4, 3e-4, 2e-4, 1e-4,
              7e-5, 5e-5, 3e-5)
KERNELS = {"ros2": valve_run, "ros3": valve_run_ros3}


def nrmse(a, ref):
    return float(np.sqrt(np.mean((a - ref) ** 2)) / (ref.max() - ref.min()))


def accuracy(run, truth):
    return max(nrmse(run.state("p_in"), truth.state("p_in")),
               nrmse(run.state("x_m"), truth.state("x_m")))


def counts(model, method, i_cmd, y0):
    """Accepted and rejected substeps, Jacobians and LU factorisations per period: the
    compiled kernel of ``ValveModel.simulate`` called with the six-entry statistics."""
    n = len(i_cmd)
    stats = np.zeros(6, dtype=np.int64)
    nu = model.params.numerics
    KERNELS[method](np.array(y0, float), 0.0, 1e-3, i_cmd, np.full(n, 10 * LPM),
                    np.full(n, 1e5), *model.arrays, model._yscale, float(nu.max_substep_s),
                    float(nu.atol), float(nu.rtol), int(nu.jacobian_max_age),
                    np.zeros((n, N_STATES)), np.zeros((n, N_AUX)), stats)
    return stats[[0, 1, 2, 5]] / n


def time_fast_all(configs, i_cmd, y0, truth, batches=7, reps=20):
    """{(method, tol): (us per step, accuracy, counts)}, the batches of every
    configuration interleaved so that the machine's load hits them alike."""
    models = {c: ValveModel(ValveModel().params.replace(numerics={"rtol": c[1], "atol": c[1]}))
              for c in configs}
    out = {}
    for c, m in models.items():
        run = m.simulate(i_cmd, 10 * LPM, y0=y0, method=c[0])
        out[c] = [np.inf, accuracy(run, truth), counts(m, c[0], i_cmd, y0)]
    for _ in range(batches):
        for c, m in models.items():
            t0 = time.perf_counter()
            for _ in range(reps):
                m.simulate(i_cmd, 10 * LPM, y0=y0, method=c[0])
            out[c][0] = min(out[c][0], (time.perf_counter() - t0) / (reps * len(i_cmd)))
    return out


def time_radau(model, i_cmd, y0, truth, rtol, reps=3):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        ref = model.simulate_reference(i_cmd, 10 * LPM, y0=y0, rtol=rtol, atol_scale=rtol)
        best = min(best, (time.perf_counter() - t0) / len(i_cmd))
    return best, accuracy(ref, truth)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="ros2",
                    help="comma list of integrators to compare: ros2, ros3")
    ap.add_argument("--tolerances", default=None,
                    help="comma list of rtol = atol (default: the valve's, 5e-3, 3e-4, 3e-5)")
    args = ap.parse_args(argv)
    methods = args.method.split(",")
    for m in methods:
        if m not in KERNELS:
            ap.error(f"--method: {m!r} is not one of {', '.join(KERNELS)}")
    base = ValveModel()
    default_tol = base.params.numerics.rtol
    tols = (tuple(float(t) for t in args.tolerances.split(",")) if args.tolerances
            else tuple(dict.fromkeys((default_tol, 5e-3, 3e-3, 3e-4, 3e-5))))
    i_cmd = np.where(np.arange(N_PERIODS) < 10, 0.3, 1.6)
    y0 = base.simulate(np.full(200, 0.3), 10 * LPM).states[-1]
    base.simulate_reference(i_cmd[:2], 10 * LPM, y0=y0, rtol=1e-3, atol_scale=1e-3)  # warm
    truth = base.simulate_reference(i_cmd, 10 * LPM, y0=y0, rtol=1e-10, atol_scale=1e-10)
    radau = {rtol: time_radau(base, i_cmd, y0, truth, rtol) for rtol in RADAU_RTOLS}
    configs = [(m, t) for m in methods for t in tols]
    match = len(methods) > 1 and "ros2" in methods and "ros3" in methods
    if match:
        configs += [("ros3", t) for t in MATCH_TOLS if ("ros3", t) not in configs]
    fast = time_fast_all(configs, i_cmd, y0, truth)
    print(f"one 1 ms valve step, 0.3 -> 1.6 A current step at 10 L/min ({N_PERIODS} periods)")
    print("accuracy = max(NRMSE p_in, NRMSE x_m) against Radau rtol 1e-10; per period: "
          "accepted / rejected substeps, Jacobians, LU factorisations")
    for method, tol in [(m, t) for m in methods for t in tols]:
        t_fast, acc_fast, cnt = fast[method, tol]
        line = (f"{method.upper()} tol {tol:.0e}{' (default)' if tol == default_tol else ''}: "
                f"{t_fast * 1e6:6.2f} us/step, accuracy {acc_fast:.1e}, {cnt[0]:.1f} / "
                f"{cnt[1]:.2f} substeps, {cnt[2]:.2f} J, {cnt[3]:.1f} LU")
        ok = [r for r in RADAU_RTOLS if radau[r][1] <= acc_fast]
        if not ok:
            print(line + "; no Radau tolerance tried was as accurate")
            continue
        rtol = ok[0]
        t_ref, acc_ref = radau[rtol]
        looser = RADAU_RTOLS.index(rtol) - 1
        bracket = ""
        if looser >= 0:
            r2 = RADAU_RTOLS[looser]
            bracket = (f" [next looser Radau rtol {r2:.0e}: {radau[r2][0] * 1e6:.0f} us, "
                       f"accuracy {radau[r2][1]:.1e}]")
        print(line)
        print(f"    Radau rtol {rtol:.0e}: {t_ref * 1e6:6.0f} us/step, accuracy {acc_ref:.1e}"
              f" | ratio {t_ref / t_fast:.0f}x (target >= 100x){bracket}")
    if match:
        print("\nmatched accuracy: for each ROS2 tolerance, the loosest ROS34PW2 tolerance "
              f"of {len(MATCH_TOLS)} (3e-2 .. 3e-5) at least as accurate")
        for tol in tols:
            t2, a2, c2 = fast["ros2", tol]
            cands = [k[1] for k in fast if k[0] == "ros3" and fast[k][1] <= a2]
            if not cands:
                print(f"ROS2 tol {tol:.0e} ({a2:.1e}): no ROS34PW2 tolerance tried as accurate")
                continue
            tol3 = max(cands)
            t3, a3, c3 = fast["ros3", tol3]
            print(f"ROS2 tol {tol:.0e}: {t2 * 1e6:6.2f} us, accuracy {a2:.1e}, "
                  f"{c2[0] + c2[1]:.1f} substeps | ROS34PW2 tol {tol3:.0e}: {t3 * 1e6:6.2f} us, "
                  f"accuracy {a3:.1e}, {c3[0] + c3[1]:.1f} substeps | ros3 / ros2 "
                  f"{t3 / t2:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
