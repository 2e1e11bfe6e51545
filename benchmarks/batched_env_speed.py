"""Cost per car-step of the batched environment, beside a Pendulum-v1 step, in one run.

Run:  .venv/bin/python benchmarks/batched_env_speed.py [--cars 1024] [--steps 200]

Prints, for each fidelity at the default 1 ms control period: the batched env's cost per
car-step at N = ``--cars`` and its ratio to one ``Pendulum-v1`` step measured in the
same run; where the time goes (physics kernel, shell kernel, the rest: action mapping,
info arrays, Python) and the integrator's substeps per period; the single env's cost
per step; and, at N = 256 on ``dynamic``,
the batched env's throughput over Gymnasium's ``SyncVectorEnv`` of 256 single envs.
Targets (issue 11): batched ``map`` <= 0.10x, ``dynamic`` <= 0.35x a Pendulum step;
``dynamic`` batched >= 10x SyncVectorEnv at N = 256.  Figures, not assertions: the
machine's load moves them; the ratios are what to compare.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba
import numpy as np

import ces_env
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv

#: The action of every car (normalised: 1.08 A), as in benchmarks/env_step_cost.py.
ACTION = 0.2


def pendulum_us(steps: int) -> float:
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    a = np.array([0.1], np.float32)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        best = min(best, (time.perf_counter() - t0) / steps * 1e6)
    return best


def batched_us(fid: str, n: int, steps: int) -> tuple[float, float, float, float]:
    """(per car-step total, physics kernel, shell kernel [us], substeps per period).

    Timed on the rough road after the 5 m fade-in (600 warm-up periods), in three
    interleaved rounds of the whole step, the physics call alone and the shell call
    alone, so that all three see the same part of the road; best round of each.
    """
    vec = SemiActiveQuarterCarVectorEnv(n, fidelity=fid, episode_duration_s=60.0)
    vec.reset(seed=0)
    acts = np.full((n, 1), ACTION, np.float32)
    for _ in range(600):
        vec.step(acts)
    sysm, batch = vec.system, vec.batch
    phys_call, shell_call = batch._bound[0], batch._bound[1]
    best = [np.inf, np.inf, np.inf]
    sub0 = sysm.substeps.sum()
    periods = 0
    for _ in range(3):
        for k, fn in enumerate((lambda: vec.step(acts), phys_call, shell_call)):
            t0 = time.perf_counter()
            for _ in range(steps):
                fn()
            best[k] = min(best[k], (time.perf_counter() - t0) / (steps * n) * 1e6)
            periods += steps if k < 2 else 0
    substeps = (sysm.substeps.sum() - sub0) / (periods * n)
    return best[0], best[1], best[2], float(substeps)


def single_us(fid: str, steps: int) -> float:
    env = gym.make(ces_env.ENV_ID, fidelity=fid, episode_duration_s=60.0)
    env.reset(seed=0)
    a = np.array([ACTION], np.float32)
    for _ in range(600):
        env.step(a)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(a)
        best = min(best, (time.perf_counter() - t0) / steps * 1e6)
    return best


def sync_vs_batched(n: int, steps: int) -> tuple[float, float]:
    """Car-steps per second of SyncVectorEnv over n single envs and of the batch (dynamic)."""
    sync = gym.make_vec(ces_env.ENV_ID, num_envs=n, vectorization_mode="sync",
                        fidelity="dynamic", episode_duration_s=60.0)
    sync.reset(seed=0)
    acts = np.full((n, 1), ACTION, np.float32)
    for _ in range(300):
        sync.step(acts)
    t0 = time.perf_counter()
    for _ in range(steps):
        sync.step(acts)
    sync_rate = steps * n / (time.perf_counter() - t0)
    vec = SemiActiveQuarterCarVectorEnv(n, fidelity="dynamic", episode_duration_s=60.0)
    vec.reset(seed=0)
    for _ in range(300):
        vec.step(acts)
    t0 = time.perf_counter()
    for _ in range(steps * 4):
        vec.step(acts)
    return sync_rate, steps * 4 * n / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=200, help="batched steps per round")
    args = ap.parse_args(argv)
    ref = pendulum_us(20000)
    print(f"numba threads: {numba.get_num_threads()}; Pendulum-v1 step {ref:.2f} us")
    targets = {"map": 0.10, "dynamic": 0.35, "linear": None}
    print(f"\nbatched, N = {args.cars}, per car-step [us] (x Pendulum):")
    print(f"{'fidelity':<10}{'total':>9}{'x Pend':>9}{'target':>9}{'physics':>10}{'shell':>9}"
          f"{'rest':>9}{'car-steps/s':>14}{'substeps':>10}")
    for fid, target in targets.items():
        tot, phys, shell, sub = batched_us(fid, args.cars, args.steps)
        tgt = f"{target:.2f}" if target else "-"
        print(f"{fid:<10}{tot:>9.3f}{tot / ref:>9.3f}{tgt:>9}{phys:>10.3f}{shell:>9.3f}"
              f"{max(tot - phys - shell, 0.0):>9.3f}{1e6 / tot:>14,.0f}{sub:>10.2f}")
    print("\nsingle env per step [us] (x Pendulum):")
    for fid in ("dynamic", "map", "linear"):
        us = single_us(fid, 3000)
        print(f"{fid:<10}{us:>9.2f}{us / ref:>9.2f}")
    sync_rate, batch_rate = sync_vs_batched(256, 20)
    print(f"\ndynamic, N = 256: SyncVectorEnv {sync_rate:,.0f} car-steps/s, batched "
          f"{batch_rate:,.0f} car-steps/s: {batch_rate / sync_rate:.1f}x (target >= 10x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
