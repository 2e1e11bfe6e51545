"""Steps per second through ``gymnasium.make`` for each fidelity, beside Pendulum-v1.

Run:  .venv/bin/python benchmarks/env_step_cost.py [--steps N] [--period S]

All environments are made with ``gymnasium.make`` (so the same wrappers apply), warmed
up, and then stepped in interleaved rounds so that machine load affects them alike; the
best round of each is reported.  Targets at a 1 ms control period (issue 3 §6):
``dynamic`` at most 2x a Pendulum-v1 step, ``map`` at most 1x.  Each fidelity is timed
with the full ``info`` and with ``info_mode="minimal"`` (``min-info``: the few keys
training reads, :data:`ces_env.env.config.MINIMAL_INFO_KEYS`).  ``--unfused`` also
times each with the single env's fused kernel off (``unfused``: the action mapping, the
physics and the shell as three calls from Python, ``CarBatch.set_fused(False)``; the same
step bit for bit), in the same interleaved rounds.  Also prints the batched environment's
cost per car.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import ces_env  # noqa: F401  (registers the environment)


def cost_us(env, action, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t0) / steps * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--period", type=float, default=1e-3, help="control period [s]")
    ap.add_argument("--unfused", action="store_true",
                    help="also time the single envs with the fused kernel off")
    ap.add_argument("--fidelity", default="dynamic,map,linear",
                    help="comma-separated fidelities (default all three)")
    ap.add_argument("--no-batched", action="store_true", help="skip the batched lines")
    args = ap.parse_args(argv)
    envs = {"Pendulum-v1": (gym.make("Pendulum-v1"), np.array([0.1], np.float32))}
    fusions = (True, False) if args.unfused else (True,)
    for fid in args.fidelity.split(","):
        for info_mode in ("full", "minimal"):
            for fused in fusions:
                env = gym.make(ces_env.ENV_ID, fidelity=fid, control_period_s=args.period,
                               episode_duration_s=60.0, info_mode=info_mode)
                env.unwrapped.batch.set_fused(fused)
                name = (fid + ("" if info_mode == "full" else " min-info")
                        + ("" if fused else " unfused"))
                envs[name] = (env, np.array([0.2], np.float32))
    for env, a in envs.values():
        env.reset(seed=0)
        cost_us(env, a, 500)  # compile / warm up
    best = {k: np.inf for k in envs}
    for _ in range(args.rounds):
        for name, (env, a) in envs.items():
            best[name] = min(best[name], cost_us(env, a, args.steps))
    ref = best["Pendulum-v1"]
    print(f"control period {args.period * 1e3:g} ms; best of {args.rounds} rounds of "
          f"{args.steps} steps")
    print(f"{'environment':<26}{'us/step':>10}{'steps/s':>12}{'x Pendulum':>12}")
    for name, us in best.items():
        print(f"{name:<26}{us:>10.1f}{1e6 / us:>12.0f}{us / ref:>12.2f}")
    n = 64
    for fid in () if args.no_batched else ("dynamic", "map"):
        vec = gym.make_vec(ces_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                           fidelity=fid, control_period_s=args.period, episode_duration_s=60.0)
        vec.reset(seed=0)
        acts = np.full((n, 1), 0.2, np.float32)
        for _ in range(50):
            vec.step(acts)
        t0 = time.perf_counter()
        for _ in range(200):
            vec.step(acts)
        per_car = (time.perf_counter() - t0) / (200 * n) * 1e6
        print(f"batched {fid} x{n}: {per_car:.1f} us per car-step "
              f"({per_car / ref:.2f} x Pendulum)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
