"""Behaviour fingerprint for refactors: record trajectories, compare two records.

A refactor must leave every number unchanged.  ``record`` runs the single environment
(1500 steps) and the 4-car vector environment (400 steps) of each fidelity with seeded
random actions and saves observations and rewards; ``compare`` says whether two records
are bit-identical (``numpy.array_equal`` on every array).  Record on the commit before
the change and after it:

    python benchmarks/fingerprint.py record before.npz
    python benchmarks/fingerprint.py record after.npz
    python benchmarks/fingerprint.py compare before.npz after.npz

(A numerics change is checked against ``solve_ivp(Radau)`` by the tests instead.)
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

import ces_env

FIDELITIES = ("dynamic", "map", "linear")


def record(path: str) -> None:
    """Run the environments and save the trajectories to ``path`` (``.npz``)."""
    out: dict[str, np.ndarray] = {}
    rng = np.random.default_rng(0)
    for fid in FIDELITIES:
        env = gym.make(ces_env.ENV_ID, fidelity=fid)
        obs, _ = env.reset(seed=3)
        observations, rewards = [obs], []
        for k in range(1500):
            action = rng.uniform(-1, 1, size=env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            rewards.append(reward)
            if terminated or truncated:
                obs, _ = env.reset(seed=k)
        out[f"{fid}_obs"], out[f"{fid}_rew"] = np.array(observations), np.array(rewards)
        venv = gym.make_vec(ces_env.ENV_ID, num_envs=4,
                            vectorization_mode="vector_entry_point", fidelity=fid)
        obs, _ = venv.reset(seed=5)
        steps = [obs]
        for _ in range(400):
            action = rng.uniform(-1, 1, size=venv.action_space.shape).astype(np.float32)
            obs, reward, _, _, _ = venv.step(action)
            steps += [obs, reward[:, None].repeat(obs.shape[1], 1)]
        out[f"{fid}_vec"] = np.array(steps)
    np.savez(path, **out)
    print(f"recorded {len(out)} arrays to {path}")


def compare(a: str, b: str) -> int:
    """Print whether the records ``a`` and ``b`` are bit-identical; exit status 0 if so."""
    ra, rb = np.load(a), np.load(b)
    if sorted(ra) != sorted(rb):
        print(f"different arrays: {sorted(ra)} against {sorted(rb)}")
        return 1
    bad = [k for k in ra if not np.array_equal(ra[k], rb[k])]
    print("bit-identical" if not bad else f"different: {bad}")
    return 1 if bad else 0


def main() -> int:
    """Command line: ``record OUT`` or ``compare A B``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("record").add_argument("out")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = parser.parse_args()
    if args.command == "record":
        record(args.out)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
