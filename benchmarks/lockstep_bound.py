"""Whether a structure-of-arrays (lock-step) batch could pay: the substeps it would take.

Run:  PYTHONPATH=. .venv/bin/python benchmarks/lockstep_bound.py [--cars 1024]
          [--steps 300] [--fidelity dynamic,map] [--method ros2,ros3]

The batch integrates each car on its own adaptive substeps (docs/model.md §12), its
states in one row per car (array-of-structures order): a car's substep touches only its
row, so the order is already the cache-friendly one.  Structure-of-arrays order pays
only where W cars share the vector lanes of one instruction stream (W = 4 float64 lanes
with AVX2, 8 with AVX-512), and that needs the W cars to take the same substeps: a
shared step sequence must satisfy every car's error control at once, and a rejection of
any car is a rejection for all.  So a lock-step group takes, in each control period, at
least about as many substep attempts as the most demanding of its cars; the per-car
scheme takes each car's own.

This script runs the batched environment (N cars, each on its own class C road at
20 m/s, the ``batched_env_speed.py`` set-up after the 5 m fade-in) and records every
car's substep attempts (accepted + rejected) in every period.  It prints, for groups of
W consecutive cars (W = 1, 2, 4, 8, 16 and the whole batch), the mean over periods and
groups of the group's largest count, over the mean count per car: the *substep
inflation* of lock-step groups of W.  Lock-step SIMD pays only if its speed-up per
substep beats the inflation; W lanes give at most W (ideal vector code, no masking, no
gather of the per-car tables).  Two action patterns: every car at the same constant
action (0.2, the favourable case) and an independent uniform random action per car and
step (RL exploration).  Counts are exact; no timings.
"""

from __future__ import annotations

import argparse

import numpy as np

from ces_env.env.vector import SemiActiveQuarterCarVectorEnv
from ces_env.physics.layout import I_ACCEPTED, I_REJECTED

#: Lane-group widths reported (the whole batch is added).
WIDTHS = (1, 2, 4, 8, 16)


def attempts_per_period(fid: str, method: str, n: int, steps: int, pattern: str,
                        seed: int = 0) -> np.ndarray:
    """Substep attempts (accepted + rejected) per period and car, shape (steps, n).

    Parameters
    ----------
    fid : str
        Fidelity.
    method : {"ros2", "ros3"}
        Integrator (``EnvConfig.integrator``).
    n : int
        Cars.
    steps : int
        Control periods (1 ms) recorded, after 600 warm-up periods.
    pattern : {"constant", "random"}
        Every car at action 0.2, or an independent uniform action per car and step.
    seed : int
        Seed of the roads and of the random actions.

    Returns
    -------
    ndarray of int
    """
    vec = SemiActiveQuarterCarVectorEnv(n, fidelity=fid, episode_duration_s=60.0,
                                        integrator=method)
    vec.reset(seed=seed)
    rng = np.random.default_rng(seed)

    def action() -> np.ndarray:
        if pattern == "constant":
            return np.full((n, 1), 0.2, np.float32)
        return rng.uniform(-1.0, 1.0, (n, 1)).astype(np.float32)

    for _ in range(600):
        vec.step(action())
    ints = vec.system.ints
    counts = np.empty((steps, n), dtype=np.int64)
    last = ints[:, I_ACCEPTED] + ints[:, I_REJECTED]
    for k in range(steps):
        vec.step(action())
        now = ints[:, I_ACCEPTED] + ints[:, I_REJECTED]
        counts[k] = now - last
        last = now
    return counts


def inflation(counts: np.ndarray, width: int) -> float:
    """Mean over periods and groups of ``width`` consecutive cars of the group's largest
    count, over the mean count per car and period."""
    steps, n = counts.shape
    groups = counts[:, : n - n % width].reshape(steps, -1, width)
    return float(groups.max(axis=2).mean() / counts.mean())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=300, help="periods recorded (1 ms each)")
    ap.add_argument("--fidelity", default="dynamic,map")
    ap.add_argument("--method", default="ros2,ros3")
    args = ap.parse_args(argv)
    widths = (*WIDTHS, args.cars)
    print(f"N = {args.cars} cars, {args.steps} periods of 1 ms after the fade-in; substep "
          "attempts (accepted + rejected) per car and period, and the inflation of "
          "lock-step groups of W cars (mean of the group's largest count / mean count)")
    head = "".join(f"{'W=' + str(w) if w != args.cars else 'W=N':>8}" for w in widths)
    print(f"{'fidelity':<9}{'method':<7}{'actions':<10}{'mean':>7}{'p95':>6}{'max':>6}{head}")
    for fid in args.fidelity.split(","):
        for method in args.method.split(","):
            for pattern in ("constant", "random"):
                c = attempts_per_period(fid, method, args.cars, args.steps, pattern)
                cells = "".join(f"{inflation(c, w):>8.2f}" for w in widths)
                print(f"{fid:<9}{method:<7}{pattern:<10}{c.mean():>7.2f}"
                      f"{np.percentile(c, 95):>6.0f}{c.max():>6d}{cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
