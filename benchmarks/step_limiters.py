"""Which states set the step size of the quarter car's ``dynamic`` integration.

Run:  PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/step_limiters.py [--periods N]
          [--seed S]

Issue 27 asks for a quasi-steady treatment of the valve's fastest pressures "if (and only
if) it keeps the accuracy".  Whether it could pay at all depends on which states limit
the ROS2 substeps: the error control accepts a substep when the largest scaled local
error ``|err_i| / (atol yscale_i + rtol |y_i|)`` is at most 1, so the state at that
maximum is the one that set the step.  This script replays the compiled integrator's
algorithm (:func:`ces_env.physics.integrator.ros2_advance_ws`: the same W-method
coefficients, error norm, step-size controller with its hold band, Jacobian age and
refresh after a rejection) in Python with numpy's solves, on the compiled right-hand
side and Jacobian of the quarter car (:func:`ces_env.physics.system_kernel.rhs_dynamic`,
:func:`~ces_env.physics.system_kernel.jacobian_dynamic`), and counts for every accepted
and rejected substep the state at the maximum.  Case: ISO 8608 class C at 20 m/s, the
current switched 1.2 / 0.3 A every 0.2 s, 1 ms control period, the default tolerances.
As a check of the replay it prints the compiled integrator's substeps on the same run
beside its own (they differ by the few substeps where a step is cut to end a period and
by rounding).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ces_env.physics.integrator import GAMMA, HOLD_FACTOR
from ces_env.physics.system import QuarterCarSystem
from ces_env.physics.system_kernel import jacobian_dynamic, project_dynamic, rhs_dynamic
from ces_env.roads import iso8608_road


def main(argv: list[str] | None = None) -> int:
    """Print, per state, the share of substeps whose error it set.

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
    ap.add_argument("--periods", type=int, default=1500, help="1 ms control periods")
    ap.add_argument("--seed", type=int, default=3, help="road seed")
    args = ap.parse_args(argv)
    road = iso8608_road("C", length_m=20.0 * args.periods * 1e-3 + 20.0,
                        rng=np.random.default_rng(args.seed), fade_in_m=5.0)
    cmds = [1.2 if (k // 200) % 2 == 0 else 0.3 for k in range(args.periods)]
    q = QuarterCarSystem(fidelity="dynamic")
    q.set_roads([road.heights_m], road.start_m, road.dx_m)
    q.reset(0, 0.8, 20.0, distance_m=0.0)
    y = q.y[0].copy()
    for c in cmds:  # the compiled integrator on the same run
        q.step(np.array([c]))
    compiled = q.substeps[0] / args.periods
    q.reset(0, 0.8, 20.0, distance_m=0.0)
    names = q.state_names
    n = y.size
    yscale, atol, rtol, h_max = q.yscale, q.atol, q.rtol, q.physics_substep_s
    jac_max_age = q.jac_max_age
    v = q.valve_model.arrays
    a = (q.envf[0], q.cp[0], q.vpar[0], *v[1:], *q._maps, q.roads[0], np.zeros(16), q.out[0])
    jac = np.zeros((n, n))
    f0, ftmp, ytmp = np.zeros(n), np.zeros(n), np.zeros(n)
    acc, rej = np.zeros(n), np.zeros(n)
    t, h, jac_age, dt = 0.0, h_max, 1 << 30, q.dt
    for period, c in enumerate(cmds):
        q.envf[0, 0] = c
        t_end = (period + 1) * dt
        while t < t_end - 1e-15 * (1.0 + t_end):
            h_free = h
            cut = t + h > t_end
            if cut:
                h = t_end - t
            rhs_dynamic(t, y, a, f0)
            if jac_age >= jac_max_age:
                jacobian_dynamic(t, y, a, f0, yscale, jac, ytmp, ftmp)
                jac_age = 0
            while True:
                w = np.eye(n) - GAMMA * h * jac
                k1 = np.linalg.solve(w, f0)
                rhs_dynamic(t + h, y + h * k1, a, ftmp)
                k2 = np.linalg.solve(w, ftmp - 2.0 * k1)
                y_new = y + 1.5 * h * k1 + 0.5 * h * k2
                e = np.abs(0.5 * h * (k1 + k2)) / (atol * yscale + rtol * np.abs(y_new))
                err = float(e.max())
                if err <= 1.0:
                    acc[int(np.argmax(e))] += 1
                    y, t = y_new, t + h
                    jac_age += 1
                    project_dynamic(y, a)
                    fac = 0.8 / math.sqrt(max(err, 1e-4))
                    if 1.0 <= fac <= HOLD_FACTOR:
                        fac = 1.0
                    h_new = min(h_max, h * min(2.0, fac))
                    if cut and fac >= 1.0 and h_new < h_free:
                        h_new = h_free
                    h = h_new
                    break
                rej[int(np.argmax(e))] += 1
                cut = False
                h *= max(0.2, 0.8 / math.sqrt(err))
                if jac_age > 0:
                    jacobian_dynamic(t, y, a, f0, yscale, jac, ytmp, ftmp)
                    jac_age = 0
    n_acc, n_rej = acc.sum(), max(rej.sum(), 1.0)
    print(f"class C, 20 m/s, current 1.2/0.3 A every 0.2 s, {args.periods} periods of 1 ms; "
          f"rtol {rtol:g}, atol {atol:g}")
    print(f"replay: {n_acc / args.periods:.2f} accepted and {rej.sum() / args.periods:.2f} "
          f"rejected substeps a period; the compiled integrator: {compiled:.2f} accepted")
    print(f"{'state':>10} {'yscale':>9} {'accepted':>9} {'rejected':>9}   (share of substeps "
          "whose largest scaled error was this state's)")
    for i in np.argsort(-(acc / n_acc + rej / n_rej)):
        if acc[i] + rej[i]:
            print(f"{names[i]:>10} {yscale[i]:>9.3g} {acc[i] / n_acc:>9.1%} {rej[i] / n_rej:>9.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
