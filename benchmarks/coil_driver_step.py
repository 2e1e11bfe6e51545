"""Current steps on the valve bench with each solenoid driver (prints a markdown table).

For the ``first_order`` driver (the default, a 2 ms lag) and the ``voltage_limited`` one
(13.5 V full bridge, 10 mH / 3.5 ohm coil, 300 Hz current loop; docs/model.md §2.5) it
steps the current command at a constant 10 L/min and prints, per step, the time to 63 %
of the delivered current's change and of the valve pressure's change, the pressure's
overshoot (ces_env.physics.reduction.step_response) and whether the pressure's t63 is
within the "about 10 ms" that CES press material states for a valve adjustment
(docs/model.md §2.6).

    python benchmarks/coil_driver_step.py
"""

from __future__ import annotations

import numpy as np

from ces_env.physics.reduction import step_response
from ces_env.physics.valve import LPM, Solenoid, ValveModel, ValveParams

Q_LPM = 10.0
DT_S = 1.0e-4
STEPS = ((0.3, 1.6), (1.6, 0.3), (0.3, 0.95), (0.95, 1.6), (1.6, 0.95), (0.95, 0.3))
DRIVERS = ("first_order", "voltage_limited")


def current_t63(params: ValveParams, i0: float, i1: float) -> float:
    """Time [s] for the delivered current to cover 63 % of the step, interpolated."""
    model = ValveModel(params)
    dt = 1.0e-5
    n0, n1 = 100, 2000
    run = model.simulate(np.r_[np.full(n0, i0), np.full(n1, i1)], Q_LPM * LPM, 1.0e5, dt)
    frac = (run.state("i")[n0 - 1:] - i0) / (i1 - i0)
    k = int(np.argmax(frac >= 0.63))
    return float(dt * (k - 1 + (0.63 - frac[k - 1]) / (frac[k] - frac[k - 1])))


def main() -> None:
    print(f"current steps at {Q_LPM:g} L/min on the valve bench (coupled variant)\n")
    print("| driver | step [A] | current t63 [ms] | pressure t63 [ms] | pressure t90 [ms] "
          "| overshoot [%] | within 10 ms |")
    print("|---|---|---|---|---|---|---|")
    for driver in DRIVERS:
        params = ValveParams(solenoid=Solenoid(driver=driver))
        for i0, i1 in STEPS:
            s = step_response(params, i0, i1, Q_LPM, dt_s=DT_S)
            ti = current_t63(params, i0, i1)
            ok = "yes" if s.t63_s <= 10.0e-3 else "no"
            print(f"| `{driver}` | {i0:g} → {i1:g} | {ti * 1e3:.2f} | {s.t63_s * 1e3:.2f} "
                  f"| {s.t90_s * 1e3:.2f} | {s.overshoot * 100:.0f} | {ok} |")


if __name__ == "__main__":
    main()
