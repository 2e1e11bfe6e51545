"""
Valve step response: from a current step to the damper force
==============================================================

The CES valve's input is the solenoid current, and between a current step and the
damper force sit the coil lag, the pilot poppet, the main poppet and the pressure
build-up in the valve volumes (the ``dynamic`` fidelity).  This strokes the default
damper on a dyno at an almost constant rebound velocity of 0.1 m/s (a slow, long sine)
and steps the current from the softest (0.3 A) to the hardest setting (1.6 A); the
time to 63 % of the force change is the lag the ``map`` fidelity stands in for.  The
run is :func:`ces_env.tools.dyno.current_step_force`, which
``benchmarks/damper_current_step.py`` uses too.
"""

import matplotlib.pyplot as plt
import numpy as np

from ces_env.tools.dyno import current_step_force

DT_S = 1e-4  # integration period of this dyno run [s]
STROKE_M = 0.15  # dyno stroke amplitude [m]: a slow sine is almost constant speed
VELOCITY_M_S = 0.1  # rebound velocity at the step [m/s]
T_STEP_S = 0.15  # the step, after the first settling [s]
WINDOW_S = 0.06  # what is recorded after the step [s]


def damper_force(current_before_a: float, current_after_a: float) -> np.ndarray:
    """Damper force [N] over the window after the step, every DT_S."""
    return current_step_force(current_before_a, current_after_a, VELOCITY_M_S,
                              stroke_m=STROKE_M, t_step_s=T_STEP_S, window_s=WINDOW_S,
                              dt_s=DT_S)


step = damper_force(0.3, 1.6)
soft = damper_force(0.3, 0.3)
hard = damper_force(1.6, 1.6)
t_ms = 1e3 * DT_S * np.arange(1, step.size + 1)
frac = (step - soft) / (hard - soft)
t63_ms = t_ms[int(np.argmax(frac >= 0.63))]
print(f"force before the step {soft[0]:.0f} N, held at 1.6 A {hard[-1]:.0f} N")
print(f"t63 of the damper force after 0.3 -> 1.6 A at {VELOCITY_M_S} m/s: {t63_ms:.1f} ms")

fig, ax = plt.subplots(figsize=(7, 4))
ax.plot(t_ms, step, label="0.3 -> 1.6 A at t = 0")
ax.plot(t_ms, hard, "--", label="held at 1.6 A")
ax.plot(t_ms, soft, ":", label="held at 0.3 A")
ax.axvline(t63_ms, color="0.6", lw=0.8)
ax.annotate(f"t63 = {t63_ms:.1f} ms", (t63_ms, 0.5 * (soft[0] + hard[-1])),
            xytext=(5, 0), textcoords="offset points")
ax.set_xlabel("time after the current step [ms]")
ax.set_ylabel("damper force [N]")
ax.set_title(f"Dynamic valve in the damper, rebound at {VELOCITY_M_S} m/s")
ax.legend()
fig.tight_layout()
