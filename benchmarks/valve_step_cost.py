"""Cost of one 1 ms valve step: compiled ROS2 path vs scipy Radau, at equal accuracy.

Run:  .venv/bin/python benchmarks/valve_step_cost.py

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

Radau costs about 0.4 ms per period nearly independently of its tolerance here: each
period is a fresh ``solve_ivp`` call (step-size selection, a numerical Jacobian, the
Newton iterations of a 3-stage implicit method), with the right-hand side a compiled
function called from Python (about 1.5 us of a call, about 15 calls per period).
"""

import time

import numpy as np

from ces_env.physics.valve import LPM, ValveModel

N_PERIODS = 40
RADAU_RTOLS = (0.3, 0.1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7)


def nrmse(a, ref):
    return float(np.sqrt(np.mean((a - ref) ** 2)) / (ref.max() - ref.min()))


def accuracy(run, truth):
    return max(nrmse(run.state("p_in"), truth.state("p_in")),
               nrmse(run.state("x_m"), truth.state("x_m")))


def time_fast(model, i_cmd, y0, truth, batches=7, reps=20):
    run = model.simulate(i_cmd, 10 * LPM, y0=y0)
    best = np.inf
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(reps):
            model.simulate(i_cmd, 10 * LPM, y0=y0)
        best = min(best, (time.perf_counter() - t0) / (reps * len(i_cmd)))
    return best, accuracy(run, truth), run.substeps / len(i_cmd)


def time_radau(model, i_cmd, y0, truth, rtol, reps=3):
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        ref = model.simulate_reference(i_cmd, 10 * LPM, y0=y0, rtol=rtol, atol_scale=rtol)
        best = min(best, (time.perf_counter() - t0) / len(i_cmd))
    return best, accuracy(ref, truth)


def main() -> None:
    base = ValveModel()
    i_cmd = np.where(np.arange(N_PERIODS) < 10, 0.3, 1.6)
    y0 = base.simulate(np.full(200, 0.3), 10 * LPM).states[-1]
    base.simulate_reference(i_cmd[:2], 10 * LPM, y0=y0, rtol=1e-3, atol_scale=1e-3)  # warm
    truth = base.simulate_reference(i_cmd, 10 * LPM, y0=y0, rtol=1e-10, atol_scale=1e-10)
    radau = {rtol: time_radau(base, i_cmd, y0, truth, rtol) for rtol in RADAU_RTOLS}
    print(f"one 1 ms valve step, 0.3 -> 1.6 A current step at 10 L/min ({N_PERIODS} periods)")
    print("accuracy = max(NRMSE p_in, NRMSE x_m) against Radau rtol 1e-10")
    default_tol = base.params.numerics.rtol
    for tol in dict.fromkeys((default_tol, 5e-3, 3e-3, 3e-4, 3e-5)):  # default first, once
        model = ValveModel(base.params.replace(numerics={"rtol": tol, "atol": tol}))
        t_fast, acc_fast, subs = time_fast(model, i_cmd, y0, truth)
        line = (f"ROS2 tol {tol:.0e}{' (default)' if tol == default_tol else ''}: "
                f"{t_fast * 1e6:6.2f} us/step, accuracy {acc_fast:.1e}, {subs:.1f} substeps")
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


if __name__ == "__main__":
    main()
