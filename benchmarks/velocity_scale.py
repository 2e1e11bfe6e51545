"""Substeps and accuracy of the ``dynamic`` valve against the poppet velocities' error scale.

Run:  PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/velocity_scale.py [--seconds S]

``Numerics.poppet_velocity_scale_m_s`` sets the scale of the pilot's and the main
poppet's velocities in the ROS2 error norm (docs/model.md §12): 0.1 m/s by default, or
None for each poppet's stroke times its natural angular frequency (0.69 and 2.0 m/s).
For each setting and tolerance this prints

1. the valve step bench: the 0.3 -> 1.6 A current step at 10 L/min over 40 periods of
   1 ms (as ``benchmarks/valve_step_cost.py``), accepted substeps a period and the NRMSE
   (over the reference's range) of the inlet pressure and the main lift against
   ``solve_ivp(Radau)`` at rtol 1e-10;
2. the closed loop: the quarter car's ``dynamic`` on ISO 8608 class C at 20 m/s, the
   current switched 1.2 / 0.3 A every 0.2 s, on two road seeds, accepted substeps a
   period and the NRMSE (over the reference's standard deviation) of the body
   acceleration, damper force, inlet pressure, main lift and tyre load against the same
   car integrated at rtol 1e-6 with substeps of at most 0.1 ms.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from ces_env.physics.system import QuarterCarSystem
from ces_env.physics.valve import LPM, ValveModel, ValveParams
from ces_env.roads import iso8608_road

SETTINGS = ((0.1, 3e-3), (0.1, 2e-3), (None, 3e-3), (None, 2e-3))
LOOP = ("body_acceleration_m_s2", "damper_force_n", "rebound_pressure_pa", "main_lift_m",
        "tyre_load_n")


def _valve(scale: float | None, rtol: float) -> ValveParams:
    p = ValveParams()
    return replace(p, numerics=replace(p.numerics, poppet_velocity_scale_m_s=scale,
                                       rtol=rtol, atol=rtol))


def _loop(params: ValveParams, seed: int, steps: int) -> tuple[np.ndarray, float]:
    q = QuarterCarSystem(valve=params, fidelity="dynamic")
    road = iso8608_road("C", length_m=20.0 * steps * 1e-3 + 20.0,
                        rng=np.random.default_rng(seed), fade_in_m=5.0)
    q.set_roads([road.heights_m], road.start_m, road.dx_m)
    q.reset(0, 0.8, 20.0, distance_m=0.0)
    rec = np.zeros((steps, len(LOOP)))
    for k in range(steps):
        q.step(np.array([1.2 if (k // 200) % 2 == 0 else 0.3]))
        rec[k] = [q.output(n)[0] for n in LOOP]
    return rec, q.substeps[0] / steps


def main(argv: list[str] | None = None) -> int:
    """Print both tables.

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
    ap.add_argument("--seconds", type=float, default=3.0, help="closed-loop run length [s]")
    args = ap.parse_args(argv)
    ref_valve = ValveModel()
    n = 40
    i_cmd = np.where(np.arange(n) < 10, 0.3, 1.6)
    y0 = ref_valve.simulate(np.full(200, 0.3), 10 * LPM).states[-1]
    ref = ref_valve.simulate_reference(i_cmd, 10 * LPM, y0=y0, rtol=1e-10, atol_scale=1e-10)
    print("valve step bench, 0.3 -> 1.6 A at 10 L/min; NRMSE over the range against Radau")
    print(f"{'velocity scale':>16}{'rtol':>8}{'substeps':>10}{'p_in':>10}{'x_m':>10}")
    for scale, rtol in SETTINGS:
        run = ValveModel(_valve(scale, rtol)).simulate(i_cmd, 10 * LPM, y0=y0)
        errs = [np.sqrt(np.mean((run.state(s) - ref.state(s)) ** 2)) / np.ptp(ref.state(s))
                for s in ("p_in", "x_m")]
        label = "natural" if scale is None else f"{scale:g} m/s"
        print(f"{label:>16}{rtol:>8.0e}{run.substeps / n:>10.2f}{errs[0]:>10.2e}"
              f"{errs[1]:>10.2e}")
    steps = int(round(args.seconds / 1e-3))
    print(f"\nclosed loop, class C at 20 m/s, {args.seconds:g} s; NRMSE over the standard "
          "deviation against rtol 1e-6")
    print(f"{'velocity scale':>16}{'rtol':>8}{'seed':>6}{'substeps':>10}"
          + "".join(f"{c.split('_')[0][:8]:>10}" for c in LOOP))
    for seed in (3, 4):
        tight = replace(ValveParams().numerics, rtol=1e-6, atol=1e-6, max_substep_s=1e-4)
        want, _ = _loop(replace(ValveParams(), numerics=tight), seed, steps)
        sd = np.std(want, axis=0)
        for scale, rtol in SETTINGS:
            got, sub = _loop(_valve(scale, rtol), seed, steps)
            errs = np.sqrt(np.mean((got - want) ** 2, axis=0)) / sd
            label = "natural" if scale is None else f"{scale:g} m/s"
            print(f"{label:>16}{rtol:>8.0e}{seed:>6}{sub:>10.2f}"
                  + "".join(f"{e:>10.2e}" for e in errs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
