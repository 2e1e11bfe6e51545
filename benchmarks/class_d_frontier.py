"""Comfort against tyre load of the skyhook-groundhook family on the RL goal's class D
scenario (issue 10 §3); prints figures.

The goal's class D road (``training.evaluate.goal_scenarios``: dynamic valve, 1 ms, 10 s,
first second discarded, ISO 8608 class D at 15 m/s), held-out test roads 20000-20004,
oracle states.  Each law's Wk-weighted RMS body acceleration and RMS dynamic tyre load
are printed relative to the best constant current (0.7 A on these roads), so that one
can see where the goal's region (Wk at least 5 % lower, tyre load at most 2 % higher)
lies on the family: the hybrid law with the tuned sky and ground gains
(``controllers/data/tuned_gains.json``) sweeps from groundhook (alpha 0) to skyhook
(alpha 1).

    python benchmarks/class_d_frontier.py [--road D-15mps|C-20mps] [--processes 2]

``--road C-20mps`` runs the goal's other scenario (class C at 20 m/s; its best constant
is 0.4 A, the reference there).
"""

from __future__ import annotations

import argparse

from controllers import (
    GroundhookContinuous,
    HybridSkyGround,
    PassiveConstant,
    SkyhookContinuous,
    evaluate,
)
from training.evaluate import goal_scenarios

#: The tuned gains of the hybrid law [N s/m] (controllers/data/tuned_gains.json).
C_SKY_N_S_PER_M = 3195.0
C_GND_N_S_PER_M = 4151.0


def main() -> None:
    """Run the sweep and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--road", choices=("D-15mps", "C-20mps"), default="D-15mps")
    args = parser.parse_args()
    scenario = [s for s in goal_scenarios("ces_env/SemiActiveQuarterCar-Comfort-v1")
                if s.name == args.road]
    ref_a = 0.7 if args.road == "D-15mps" else 0.4  # the best constant on these roads
    laws = {f"constant {i:.1f} A": PassiveConstant(i) for i in (ref_a - 0.1, ref_a, ref_a + 0.1)}
    laws["skyhook 3312 N s/m"] = SkyhookContinuous(c_sky_n_s_per_m=3312.0)
    for alpha in (0.95, 0.9, 0.85, 0.8, 0.75, 0.5):
        laws[f"hybrid alpha {alpha:g}"] = HybridSkyGround(
            alpha=alpha, c_sky_n_s_per_m=C_SKY_N_S_PER_M, c_gnd_n_s_per_m=C_GND_N_S_PER_M)
    laws["groundhook 4122 N s/m"] = GroundhookContinuous(c_gnd_n_s_per_m=4122.0)
    table = evaluate(laws, scenario, range(20000, 20005), processes=args.processes,
                     keep_series=False).table
    ref = f"constant {ref_a:.1f} A"
    wk0 = table.value("awk_rms_m_s2", controller=ref)
    ty0 = table.value("tyre_load_rms_ratio", controller=ref)
    print(f"{args.road}, dynamic valve, roads 20000-20004; relative to {ref}")
    print(f"{'law':<24}{'Wk RMS [m/s^2]':>16}{'':>9}{'tyre load RMS [-]':>19}{'':>9}")
    for name in laws:
        wk = table.value("awk_rms_m_s2", controller=name)
        ty = table.value("tyre_load_rms_ratio", controller=name)
        print(f"{name:<24}{wk:>16.3f}{100 * (wk / wk0 - 1):>+8.1f}%"
              f"{ty:>19.4f}{100 * (ty / ty0 - 1):>+8.1f}%")


if __name__ == "__main__":
    main()
