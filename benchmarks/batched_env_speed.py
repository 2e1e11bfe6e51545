"""Cost per car-step of the batched environment, beside a Pendulum-v1 step, in one run.

Run:  .venv/bin/python benchmarks/batched_env_speed.py [--cars 1024] [--steps 200]
          [--linear-algebra dense,block] [--method ros2,ros3] [--fidelity dynamic,map,linear]
          [--no-single]

Prints, for each fidelity at the default 1 ms control period: the batched env's cost per
car-step at N = ``--cars`` and its ratio to one ``Pendulum-v1`` step timed just before
and just after it (the lesser of the two: a load spike then slows the reference no more
than it slows the row); where the time goes (physics kernel, shell kernel, the rest: action mapping,
info arrays, Python) and the integrator's substeps per period; then where the physics
time goes (accepted and rejected substeps, Jacobians and right-hand sides per period, the
CPU time per right-hand side, and how many right-hand sides the target would allow); the
single env's cost per step, with the full ``info`` and with ``info_mode="minimal"``; and,
at N = 256 on ``dynamic``, the batched env's throughput
over Gymnasium's ``SyncVectorEnv`` of 256 single envs.
Targets (issue 11): batched ``map`` <= 0.10x, ``dynamic`` <= 0.35x a Pendulum step;
``dynamic`` batched >= 10x SyncVectorEnv at N = 256.  Figures, not assertions: the
machine's load moves them; the ratios are what to compare.  ``--linear-algebra
dense,block`` repeats the batched rows and the single env with each factorisation of
``W`` (docs/model.md §12; ``default`` is the package's choice, the dense LU for the
quarter car), beside the same Pendulum reference.  ``--method ros2,ros3`` does the same
with each integrator (``SystemNumerics.method``, docs/model.md §12: ROS2 and the
third-order ROS34PW2; ``default`` is the package's choice per fidelity), its right-hand
sides counted as that method evaluates them; ``--fidelity`` picks the fidelities and
``--no-single`` leaves out the single env and ``SyncVectorEnv`` parts.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numba
import numpy as np

import ces_env
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv
from ces_env.physics.integrator import (
    _block_lu_factor,
    _block_lu_solve,
    _lu_factor,
    _lu_solve,
    set_block_lu,
)
from ces_env.physics.layout import I_ACCEPTED, I_FACTORIZATIONS, I_JACOBIANS, I_REJECTED
from ces_env.physics.system import SystemNumerics
from ces_env.physics.system_kernel import N_CAR, N_DYNAMIC, N_FD_COLUMNS_DYNAMIC, N_REDUCED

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


def use_method(system, method: str) -> None:
    """Set a quarter-car system's integrator to ``method`` ("default": left alone)."""
    if method != "default":
        system.set_method(method)


def use_lu(system, mode: str) -> None:
    """Set a quarter-car system's workspaces to ``mode``'s LU ("default": left alone)."""
    if mode == "default":
        return
    n = system.n_states
    set_block_lu(system.work, n, (N_CAR, n - N_CAR) if mode == "block" else None)


def batched_us(fid: str, n: int, steps: int, mode: str = "default",
               method: str = "default") -> tuple[float, float, float, np.ndarray]:
    """(per car-step total, physics kernel, shell kernel [us], integrator counts).

    Timed on the rough road after the 5 m fade-in (600 warm-up periods), in three
    interleaved rounds of the whole step, the physics call alone and the shell call
    alone, so that all three see the same part of the road; best round of each.  The
    counts are per control period and car: accepted and rejected substeps, Jacobians, LU
    factorisations.
    """
    vec = SemiActiveQuarterCarVectorEnv(n, fidelity=fid, episode_duration_s=60.0)
    vec.reset(seed=0)
    use_lu(vec.system, mode)
    use_method(vec.system, method)
    acts = np.full((n, 1), ACTION, np.float32)
    for _ in range(600):
        vec.step(acts)
    sysm, batch = vec.system, vec.batch
    phys_call, shell_call = batch._bound[0], batch._bound[1]
    best = [np.inf, np.inf, np.inf]
    cols = [I_ACCEPTED, I_REJECTED, I_JACOBIANS, I_FACTORIZATIONS]
    counts0 = sysm.ints[:, cols].sum(axis=0)
    periods = 0
    for _ in range(3):
        for k, fn in enumerate((lambda: vec.step(acts), phys_call, shell_call)):
            t0 = time.perf_counter()
            for _ in range(steps):
                fn()
            best[k] = min(best[k], (time.perf_counter() - t0) / (steps * n) * 1e6)
            periods += steps if k < 2 else 0
    counts = (sysm.ints[:, cols].sum(axis=0) - counts0) / (periods * n)
    return best[0], best[1], best[2], counts


#: Right-hand sides of one Jacobian: ``dynamic`` takes forward differences in the car's
#: four states and the valve inlet pressure and the valve's own slopes analytically
#: (``jacobian_dynamic``, about 1.5 right-hand sides more); ``map`` and ``linear`` take
#: forward differences in all five states.
RHS_PER_JACOBIAN = {"dynamic": N_FD_COLUMNS_DYNAMIC, "map": N_REDUCED, "linear": N_REDUCED}


def rhs_per_period(counts: np.ndarray, fid: str, method: str = "ros2"
                   ) -> tuple[float, float]:
    """Right-hand sides per control period, all of them and those of the Jacobians.

    ``ros2_advance_ws`` evaluates the right-hand side once per accepted substep (at its
    start; a rejected retry reuses it), once per attempt (the second stage), the
    Jacobian's finite-difference columns (:data:`RHS_PER_JACOBIAN`), and the batch kernel
    once more at the end of the period for the outputs; ``ros3_advance_ws`` three times
    per attempt (its stages 2-4) instead of once.
    """
    acc, rej, jac, _ = counts
    stages = 3 if method == "ros3" else 1
    return (acc + stages * (acc + rej) + jac * RHS_PER_JACOBIAN[fid] + 1.0,
            jac * RHS_PER_JACOBIAN[fid])


@numba.njit
def _lu_loop(a0: np.ndarray, a: np.ndarray, piv: np.ndarray, reps: int, na: int) -> None:
    for _ in range(reps):
        a[:, :] = a0
        if na > 0:
            _block_lu_factor(a, piv, na, a.shape[0] - na)
        else:
            _lu_factor(a, piv)


@numba.njit
def _solve_loop(a: np.ndarray, piv: np.ndarray, b: np.ndarray, reps: int, na: int) -> None:
    for k in range(reps):
        b[0] = k
        if na > 0:
            _block_lu_solve(a, piv, na, a.shape[0] - na, b)
        else:
            _lu_solve(a, piv, b)


def linear_algebra_us(n: int, reps: int = 200_000, block: bool = False
                      ) -> tuple[float, float]:
    """One LU factorisation and one pair of solves (a substep's two stages) [us], n x n.

    The integrator's own kernels on a well-conditioned n x n matrix, best of three;
    ``block``: the block LU with the car's 4 states leading and one trailing block.
    """
    na = N_CAR if block else 0
    a0 = np.eye(n) * (n + 1.0) + np.arange(n * n).reshape((n, n)) % 7 / 7.0
    a, piv, b = np.empty((n, n)), np.zeros(n, dtype=np.int64), np.ones(n)
    _lu_loop(a0, a, piv, 10, na)
    _solve_loop(a, piv, b, 10, na)
    best = [np.inf, np.inf]
    for _ in range(3):
        t0 = time.perf_counter()
        _lu_loop(a0, a, piv, reps, na)
        t1 = time.perf_counter()
        _solve_loop(a, piv, b, reps, na)
        t2 = time.perf_counter()
        best = [min(best[0], (t1 - t0) / reps * 1e6), min(best[1], 2 * (t2 - t1) / reps * 1e6)]
    return best[0], best[1]


def single_us(fid: str, steps: int, mode: str = "default", method: str = "default",
              **config) -> float:
    env = gym.make(ces_env.ENV_ID, fidelity=fid, episode_duration_s=60.0, **config)
    env.reset(seed=0)
    use_lu(env.unwrapped.system, mode)
    use_method(env.unwrapped.system, method)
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


def sync_vs_batched(n: int, steps: int, rounds: int = 3) -> tuple[float, float]:
    """Car-steps per second of SyncVectorEnv over n single envs and of the batch (dynamic).

    Both warmed up past the fade-in (300 periods), then timed in ``rounds`` interleaved
    rounds (``steps`` periods of SyncVectorEnv, four times as many of the batch), so that
    the machine's load hits them alike; the best round of each.
    """
    acts = np.full((n, 1), ACTION, np.float32)
    sync = gym.make_vec(ces_env.ENV_ID, num_envs=n, vectorization_mode="sync",
                        fidelity="dynamic", episode_duration_s=60.0)
    vec = SemiActiveQuarterCarVectorEnv(n, fidelity="dynamic", episode_duration_s=60.0)
    runs = [(sync, steps), (vec, steps * 4)]
    for env, _ in runs:
        env.reset(seed=0)
        for _ in range(300):
            env.step(acts)
    best = [np.inf, np.inf]
    for _ in range(rounds):
        for i, (env, k) in enumerate(runs):
            t0 = time.perf_counter()
            for _ in range(k):
                env.step(acts)
            best[i] = min(best[i], time.perf_counter() - t0)
    return steps * n / best[0], steps * 4 * n / best[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cars", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=200, help="batched steps per round")
    ap.add_argument("--linear-algebra", default="default",
                    help="comma list of LU settings to compare side by side: default, "
                         "dense, block")
    ap.add_argument("--method", default="default",
                    help="comma list of integrators to compare side by side: default, "
                         "ros2, ros3")
    ap.add_argument("--fidelity", default="dynamic,map,linear",
                    help="comma list of fidelities")
    ap.add_argument("--no-single", action="store_true",
                    help="leave out the single env and the SyncVectorEnv comparison")
    args = ap.parse_args(argv)
    modes = args.linear_algebra.split(",")
    for m in modes:
        if m not in ("default", "dense", "block"):
            ap.error(f"--linear-algebra: {m!r} is not one of default, dense, block")
    methods = args.method.split(",")
    for m in methods:
        if m not in ("default", "ros2", "ros3"):
            ap.error(f"--method: {m!r} is not one of default, ros2, ros3")
    fids = args.fidelity.split(",")
    for f in fids:
        if f not in ("dynamic", "map", "linear"):
            ap.error(f"--fidelity: {f!r} is not one of dynamic, map, linear")
    ref = pendulum_us(20000)
    print(f"numba threads: {numba.get_num_threads()}; Pendulum-v1 step {ref:.2f} us (and "
          "timed again just before and after each row: 'Pend', the lesser of the two, is "
          "that row's reference)")
    targets = {f: t for f, t in {"map": 0.10, "dynamic": 0.35, "linear": None}.items()
               if f in fids}
    print(f"\nbatched, N = {args.cars}, per car-step [us] (x Pendulum):")
    print(f"{'fidelity':<10}{'LU':>8}{'method':>8}{'total':>9}{'Pend':>7}{'x Pend':>9}"
          f"{'target':>9}{'physics':>10}{'shell':>9}{'rest':>9}{'car-steps/s':>14}"
          f"{'substeps':>10}")
    threads = numba.get_num_threads()
    budget_rows = []
    for fid, target in targets.items():
        for mode in modes:
            for method in methods:
                p0 = pendulum_us(5000)
                tot, phys, shell, counts = batched_us(fid, args.cars, args.steps, mode,
                                                      method)
                ref = min(p0, pendulum_us(5000))  # the Pendulum step beside this row
                used = (SystemNumerics(method=None if method == "default" else method)
                        .integrator(fid))
                tgt = f"{target:.2f}" if target else "-"
                print(f"{fid:<10}{mode:>8}{used:>8}{tot:>9.3f}{ref:>7.2f}{tot / ref:>9.3f}{tgt:>9}"
                      f"{phys:>10.3f}{shell:>9.3f}{max(tot - phys - shell, 0.0):>9.3f}"
                      f"{1e6 / tot:>14,.0f}{counts[0]:>10.2f}")
                n_states = N_DYNAMIC if fid == "dynamic" else N_REDUCED
                rhs, rhs_jac = rhs_per_period(counts, fid, used)
                # CPU time per period (threads assumed to scale), split by the
                # integrator's counts: LU factorisations and solves at their own measured
                # cost, the rest is the right-hand sides (with the error norm and the
                # projection); ROS34PW2 solves twice as often per attempt as ROS2
                lu_us, solve_us = linear_algebra_us(n_states, block=mode == "block")
                cpu = phys * threads
                t_lu = counts[3] * lu_us
                t_solve = (counts[0] + counts[1]) * solve_us * (2 if used == "ros3" else 1)
                per_rhs = max(cpu - t_lu - t_solve, 0.0) / rhs
                budget = target * ref * threads if target else float("nan")
                budget_rows.append((f"{fid} {mode} {used}", *counts, rhs, rhs_jac, cpu, t_lu,
                                    t_solve, per_rhs, budget))
    print("\nwhere the physics time goes, per control period and car (CPU time = physics x "
          f"{threads} threads; LU and solves at their cost timed alone):")
    print(f"{'fidelity':<22}{'accepted':>9}{'rejected':>9}{'Jacobians':>10}{'LU':>6}{'rhs':>7}"
          f"{'of J':>7}{'CPU us':>8}{'LU us':>7}{'solve us':>9}{'us/rhs':>8}{'CPU at target':>15}")
    for (fid, acc, rej, jac, lu, rhs, rhs_jac, cpu, t_lu, t_solve, per_rhs,
         budget) in budget_rows:
        b = f"{budget:.1f}" if np.isfinite(budget) else "-"
        print(f"{fid:<22}{acc:>9.2f}{rej:>9.2f}{jac:>10.2f}{lu:>6.2f}{rhs:>7.1f}{rhs_jac:>7.1f}"
              f"{cpu:>8.2f}{t_lu:>7.2f}{t_solve:>9.2f}{per_rhs:>8.3f}{b:>15}")
    print("(rhs: right-hand sides per period, 'of J' those of the Jacobians; CPU at target: "
          "the CPU time per period and car the target allows)")
    if args.no_single:
        return 0
    print("\nsingle env per step [us] (x Pendulum):")
    print(f"{'fidelity':<10}{'LU':>8}{'method':>8}{'full info':>11}{'Pend':>7}{'x Pend':>8}"
          f"{'min info':>10}{'x Pend':>8}")
    for fid in fids:
        for mode in modes:
            for method in methods:
                p0 = pendulum_us(5000)
                us = single_us(fid, 3000, mode, method)
                us_min = single_us(fid, 3000, mode, method, info_mode="minimal")
                ref = min(p0, pendulum_us(5000))
                print(f"{fid:<10}{mode:>8}{method:>8}{us:>11.2f}{ref:>7.2f}{us / ref:>8.2f}"
                      f"{us_min:>10.2f}{us_min / ref:>8.2f}")
    sync_rate, batch_rate = sync_vs_batched(256, 20)
    print(f"\ndynamic, N = 256: SyncVectorEnv {sync_rate:,.0f} car-steps/s, batched "
          f"{batch_rate:,.0f} car-steps/s: {batch_rate / sync_rate:.1f}x (target >= 10x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
