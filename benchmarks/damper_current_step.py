"""Damper force after a current step at constant piston speed (prints figures).

The valve bench's step (``ces-valve bench``) feeds a fixed flow into the valve's 2 cm^3
inlet; in the damper the valve sits behind the rebound chamber, the piston leak and the
bleed, and what the car feels is the damper force.  This strokes the default damper on
the ``dynamic`` dyno at a nearly constant rebound velocity (a slow, long sine) and steps
the current 0.3 -> 1.6 A; it prints the time to 63 % of the force change and the
overshoot beyond the force of a run held at 1.6 A throughout, with rigid and with
compressible chambers.

    python benchmarks/damper_current_step.py
"""

from __future__ import annotations

import numpy as np

from ces_env.physics.damper import DamperParams
from ces_env.tools.dyno import current_step_force

DT_S = 1e-4
STROKE_M = 0.15
T_STEP_S = 0.15  # the stroke stays inside the 60/70 mm clearances up to 0.2 m/s
WINDOW_S = 0.08


def force_after(current_before_a: float, current_after_a: float, velocity_m_s: float,
                compressible: bool) -> np.ndarray:
    """Damper force [N] over the window after the step, sampled every DT_S."""
    return current_step_force(current_before_a, current_after_a, velocity_m_s,
                              damper=DamperParams(chamber_compressibility=compressible),
                              stroke_m=STROKE_M, t_step_s=T_STEP_S, window_s=WINDOW_S,
                              dt_s=DT_S)


def step_figures(velocity_m_s: float, compressible: bool) -> tuple[float, float]:
    """(t63 [s], overshoot [fraction of the force change]) of a 0.3 -> 1.6 A step."""
    f = force_after(0.3, 1.6, velocity_m_s, compressible)
    soft = force_after(0.3, 0.3, velocity_m_s, compressible)
    hard = force_after(1.6, 1.6, velocity_m_s, compressible)
    change = hard - soft
    frac = (f - soft) / change
    t63 = DT_S * (1 + int(np.argmax(frac >= 0.63)))
    overshoot = float(np.max(f - hard) / change[-1])
    return t63, overshoot


def main() -> None:
    print("damper force step 0.3 -> 1.6 A at constant rebound velocity (dynamic)")
    for compressible in (False, True):
        for v in (0.05, 0.1, 0.2):
            t63, over = step_figures(v, compressible)
            print(f"  chambers {'compressible' if compressible else 'rigid       '} "
                  f"v {v:4.2f} m/s: t63 {t63 * 1e3:5.1f} ms, overshoot {over * 100:4.0f} %")


if __name__ == "__main__":
    main()
