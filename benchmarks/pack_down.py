"""Ride height under constant currents (issue 9 §1 "no pack-down"); prints figures.

Class C at 20 m/s, 10 s, seeds 0-2: the mean deflection after the first second (the
ride-height change, ``ride_height_change_m``) and the dynamic travel, per constant
current.  A 50 mm cosine bump at 10 m/s: the ride height 1.5 s after the bump, taken as
the mean deflection over the following second (one body period), so that the body's
decaying oscillation is not read as a ride-height error.

    python benchmarks/pack_down.py [--fidelity dynamic|map|linear]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ces_env  # noqa: F401  (registers the environment)

CURRENTS_A = (0.3, 0.6, 1.0, 1.3, 1.6)
DT_S = 1e-3


def deflection_trace(fidelity: str, road: dict, current_a: float, duration_s: float,
                     seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and deflection [m] of one constant-current episode."""
    env = gym.make("ces_env/SemiActiveQuarterCar-v1", fidelity=fidelity, road=road,
                   episode_duration_s=duration_s, control_period_s=DT_S,
                   action_mode="amperes")
    env.reset(seed=seed)
    action = np.array([current_a], np.float32)
    d = []
    for _ in range(int(round(duration_s / DT_S))):
        _, _, term, trunc, info = env.step(action)
        d.append(info["deflection_m"])
        if term or trunc:
            break
    d = np.asarray(d)
    return DT_S * np.arange(1, d.size + 1), d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="dynamic", choices=("dynamic", "map", "linear"))
    a = ap.parse_args()
    print(f"{a.fidelity}: class C, 20 m/s, 10 s; ride-height change after 1 s / dynamic "
          "travel [mm], seeds 0 1 2")
    for cur in CURRENTS_A:
        cells = []
        for seed in (0, 1, 2):
            t, d = deflection_trace(a.fidelity, {"road_class": "C", "speed_m_s": 20.0},
                                    cur, 10.0, seed)
            keep = d[t > 1.0]
            cells.append(f"{keep.mean() * 1e3:7.1f} / {keep.std() * 1e3:4.1f}")
        print(f"  {cur:.1f} A  " + "   ".join(cells))
    print("50 mm bump at 10 m/s: ride height (mean over 1 s) from 1.5 s after the bump [mm]")
    road = {"kind": "bump", "speed_m_s": 10.0, "event_height_m": 0.05, "event_length_m": 0.5}
    for cur in CURRENTS_A:
        t, d = deflection_trace(a.fidelity, road, cur, 5.0, 0)
        t0 = t[np.argmax(np.abs(d) > 1e-3)]
        win = (t >= t0 + 1.5) & (t < t0 + 2.5)
        print(f"  {cur:.1f} A  {d[win].mean() * 1e3:6.2f}")


if __name__ == "__main__":
    main()
