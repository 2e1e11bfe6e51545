"""The soft and hard ends of the default damper, as issue 9 measures them (prints figures).

Runs ``ces_env.tools.dyno.run_dyno`` (``dynamic`` fidelity by default; ``--fidelity map`` is
faster) at 0.3, 0.6, 1.0 and 1.6 A from 0.002 to 1 m/s and prints, per current, the
equivalent damping of :meth:`ces_env.tools.dyno.DynoResult.equivalent_damping` (LS fit over
+-0.5 m/s, secants at 0.05 and 0.1 m/s), the rebound/compression ratio, the damping ratio
on the default car (critical damping ``2 sqrt(k_s m_s)``) and the gas-compensated forces.

    python benchmarks/damper_soft_end.py [--fidelity dynamic|map|linear]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ces_env.physics.car import QuarterCarParams
from ces_env.tools.dyno import run_dyno

VELOCITIES = (0.002, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 1.0)
CURRENTS = (0.3, 0.6, 1.0, 1.6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="dynamic", choices=("dynamic", "map", "linear"))
    args = ap.parse_args()
    car = QuarterCarParams()
    c_crit = 2.0 * math.sqrt(car.spring_rate_n_per_m * car.sprung_mass_kg)
    r = run_dyno(VELOCITIES, CURRENTS, fidelity=args.fidelity)
    print(f"{args.fidelity} dyno, stroke +-25 mm; gas force removed; critical damping "
          f"{c_crit:.0f} N s/m")
    print("current  LS fit [N s/m] (zeta)  secant 0.05  secant 0.1  reb/comp 0.1  0.5")
    eq = {c: r.equivalent_damping(c) for c in CURRENTS}
    for c in CURRENTS:
        e = eq[c]
        print(f"{c:5.2f} A  {e['ls']:8.0f} ({e['ls'] / c_crit:4.2f})   {e['secant_0.05']:9.0f}"
              f"  {e['secant_0.1']:10.0f}  {e['ratio_0.1']:12.2f}  {e['ratio_0.5']:4.2f}")
    print(f"hard/soft force ratio at 0.05 m/s: "
          f"{eq[CURRENTS[-1]]['secant_0.05'] / eq[CURRENTS[0]]['secant_0.05']:.1f}")
    print("gas-compensated peak forces [N] at v [m/s]: " + " ".join(f"{v:g}" for v in VELOCITIES))
    for k, c in enumerate(CURRENTS):
        reb = r.rebound_force_n[k] - r.gas_force_at_peak_n
        comp = r.compression_force_n[k] - r.gas_force_at_peak_n
        print(f"  {c:4.2f} A rebound     " + " ".join(f"{x:6.0f}" for x in reb))
        print(f"  {c:4.2f} A compression " + " ".join(f"{x:6.0f}" for x in np.asarray(comp)))


if __name__ == "__main__":
    main()
