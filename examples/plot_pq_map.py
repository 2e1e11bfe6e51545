"""
The valve's p-Q map
===================

The steady pressure drop of the CES valve against flow at several solenoid currents:
what a flow bench measures and what the ``map`` fidelity reads instead of integrating
the valve's eight states.  :func:`ces_env.physics.reduction.steady_map` computes it
from the dynamic model (each point held until the pressure is steady) and caches it
in ``~/.cache/ces_env``; here a small grid of its own keeps the example short.  Below
about 0.55 A the armature return spring holds the pilot open, so the soft curves are a
current-controlled bleed; above it the pilot controls the pressure.
"""

import matplotlib.pyplot as plt
import numpy as np

from ces_env.physics.reduction import steady_map

CURRENTS_A = (0.3, 0.6, 0.9, 1.2, 1.6)  # solenoid currents [A]
Q_LPM = (0.0, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0)  # flow grid [L/min]

pq = steady_map(currents_a=CURRENTS_A, q_lpm=Q_LPM, hold_s=0.03, use_cache=False)
q_fine = np.linspace(0.0, 40.0, 81)  # [L/min]

fig, ax = plt.subplots(figsize=(7, 4.5))
for k, i_a in enumerate(pq.currents_a):
    line, = ax.plot(np.asarray(Q_LPM), pq.dp_pa[k] / 1e5, "o")
    dp = pq.pressure_drop(q_fine / 6e4, np.full_like(q_fine, i_a))
    ax.plot(q_fine, dp / 1e5, color=line.get_color(), label=f"{i_a:.1f} A")
ax.set_xlabel("flow Q [L/min]")
ax.set_ylabel("pressure drop [bar]")
ax.set_title("Steady p(Q, i) of the dynamic valve (dots: computed, lines: the map)")
ax.legend(title="current")
fig.tight_layout()
print("dp at 10 L/min [bar]:", np.round(pq.dp_pa[:, Q_LPM.index(10.0)] / 1e5, 1))
