"""
Skyhook against passive on one road, in ISO 2631 terms
======================================================

The tuned continuous skyhook (the gains of ``controllers/data/tuned_gains.json``) and
two passive settings on the same ISO 8608 class C road at 20 m/s, on the ``dynamic``
valve, through the evaluation harness (:func:`controllers.evaluate`): every controller
sees the same road (common random numbers, one seed).  Comfort is the RMS of the body
acceleration weighted by ISO 2631-1's Wk filter.  Three seconds keep the example quick;
the claims of the project use 20 reserved roads and their intervals (Results).
"""

import matplotlib.pyplot as plt

from controllers import PassiveConstant, Scenario, default_laws, evaluate

scenario = Scenario(name="C-20mps", fidelity="dynamic", duration_s=3.0, discard_s=0.5,
                    road={"kind": "iso8608", "road_class": "C", "speed_m_s": 20.0})
skyhook = next(c for c in default_laws() if c.name == "skyhook")  # the tuned gains
laws = [PassiveConstant("softest"), PassiveConstant("hardest"), skyhook]
result = evaluate(laws, scenario, seeds=[0])

for row in result.table.rows:
    print(f"{row['controller']:16s} Wk RMS {row['awk_rms_m_s2']:.3f} m/s^2, "
          f"tyre load RMS {row['tyre_load_rms_ratio']:.3f} of static")

fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
for (name, _, _), series in result.series.items():
    t = series["t_s"]
    ax.plot(t, series["weighted_body_acceleration_m_s2"], lw=0.8, label=name)
    bx.plot(t, series["current_a"], lw=0.8, label=name)
ax.set_ylabel("Wk-weighted body\nacceleration [m/s^2]")
ax.legend(ncol=3, fontsize="small")
bx.set_ylabel("current [A]")
bx.set_xlabel("time [s]")
ax.set_title("ISO 8608 class C at 20 m/s, dynamic valve, seed 0")
fig.tight_layout()
