"""Comfort and tyre load against the seal friction (docs/model.md §3.8, issue 24 item 3).

ISO 8608 classes A, B (smooth) and C at 20 m/s, 10 s (the first second discarded), the
``map`` fidelity by default, road seeds 0-2; the softest passive damper and the tuned
continuous skyhook; seal friction 0 (the default: off), 25, 50 and 100 N with the
default 5 mm/s regularisation.  Prints one markdown table: the ISO 2631-1 Wk-weighted
body acceleration RMS [m/s^2] and the dynamic tyre load RMS over the static load [-],
mean over the seeds, and the change of Wk RMS against 0 N.  Figures, not assertions.

    python benchmarks/friction_comfort.py [--fidelity map|dynamic|linear] [--seeds 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ces_env.physics.damper import DamperParams
from controllers import PassiveConstant, Scenario, default_laws, evaluate

FRICTIONS_N = (0.0, 25.0, 50.0, 100.0)
ROADS = ("A", "B", "C")
SPEED_M_S = 20.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="map", choices=("dynamic", "map", "linear"))
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()
    seeds = list(range(a.seeds))
    sky = next(c for c in default_laws() if c.name == "skyhook")
    laws = {"passive_softest": PassiveConstant("softest"), "skyhook (tuned)": sky}
    print(f"# python benchmarks/friction_comfort.py --fidelity {a.fidelity} --seeds {a.seeds}")
    print(f"# ISO 8608 at {SPEED_M_S:g} m/s, 10 s (first 1 s discarded), road seeds "
          f"{seeds[0]}-{seeds[-1]} (mean), seal_friction_velocity_m_s = 5 mm/s")
    print()
    print("| road | controller | F_c [N] | Wk RMS [m/s^2] | vs 0 N | tyre load RMS / static |")
    print("|---|---|---|---|---|---|")
    t0 = time.time()
    for road in ROADS:
        scenarios = [Scenario(name=f"{road}-{f:g}N", fidelity=a.fidelity, duration_s=10.0,
                              road={"kind": "iso8608", "road_class": road,
                                    "speed_m_s": SPEED_M_S},
                              env_kwargs={"damper": DamperParams(seal_friction_n=f)})
                     for f in FRICTIONS_N]
        res = evaluate(laws, scenarios, seeds, keep_series=False)
        for fail in res.failures:
            print(f"failed: {fail}")
        for name in laws:
            ref = None
            for f, sc in zip(FRICTIONS_N, scenarios, strict=True):
                rows = res.table.where(controller=name, scenario=sc.name)
                awk = float(np.mean(rows.column("awk_rms_m_s2")))
                tyre = float(np.mean(rows.column("tyre_load_rms_ratio")))
                ref = awk if ref is None else ref
                print(f"| {road} | {name} | {f:g} | {awk:.3f} | {awk / ref - 1:+.0%} | "
                      f"{tyre:.3f} |", flush=True)
    print(f"\n({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
