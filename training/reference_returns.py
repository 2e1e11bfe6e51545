"""Reference returns of the RL task presets: what "learned something" means.

``python -m training.reference_returns`` plays passive softest, the best constant
current (searched by the preset's own return on a 0.1 A grid), passive hardest and the
tuned laws (skyhook, oracle and production sensors; SH-ADD; clipped LQR; their gains
tuned at 1 ms, played here at the preset's 5 ms) on every preset, one episode per test
road (:data:`training.protocol.TEST_SEEDS`), the same roads on which ``ces-train``
reports its agents, and on the validation roads its learning curves show; it prints
Markdown tables and, with ``--write``, stores the figures in
``training/data/reference_returns.json`` (``ces-train``'s summaries and progress lines
quote them).

The figures are the return per second (the presets' reward is per second, normalised
so that the softest setting scores about -1), the RMS of the env's online Wk-weighted
body acceleration and of F_dyn / F_static over the whole episode: the definitions of the
training-time evaluation (:func:`training.envs.evaluate_on_seeds`).

``--calibrate`` re-measures the softest setting's mean costs that normalise the presets'
reward (:data:`ces_env.env.presets.SOFTEST_COSTS`) and prints them beside the shipped ones
(paste them there after a physics change; a test checks the -1 per second).

Nothing here needs torch.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ces_env import TASK_IDS
from ces_env.common.provenance import git_revision
from ces_env.env.presets import SOFTEST_COSTS, task_preset
from ces_env.env.single import SemiActiveQuarterCarEnv
from controllers import PassiveConstant, evaluate
from training.evaluate import compare_controllers, scenario_for
from training.protocol import TEST_SEEDS, VALIDATION_SEEDS, held_out_seeds

#: Where ``--write`` stores the figures.
REFERENCE_FILE = Path(__file__).resolve().parent / "data" / "reference_returns.json"
#: Road seeds of the calibration of :data:`ces_env.env.presets.SOFTEST_COSTS`.
CALIBRATION_SEEDS = tuple(range(100, 140))
#: Laws of the reference table (names of :func:`training.evaluate.compare_controllers`).
REFERENCE_LAWS = ("passive_hardest", "skyhook", "skyhook[sensors]", "sh_add", "lqr")


def calibrate(seeds: Sequence[int] = CALIBRATION_SEEDS, task: str = "Comfort"
              ) -> dict[str, float]:
    """The softest setting's mean per-step costs on the presets' road.

    Parameters
    ----------
    seeds : sequence of int
        Road seeds, one episode each (default :data:`CALIBRATION_SEEDS`).
    task : str
        The preset whose configuration is played (:func:`ces_env.env.presets.task_preset`).

    Returns
    -------
    dict
        :class:`ces_env.env.presets.SoftestCosts` fields, means over every step of one
        episode per seed.
    """
    cfg = task_preset(task).config(action_mode="amperes")
    env = SemiActiveQuarterCarEnv(cfg)
    lo = env.current_range_a[0]
    f_st = cfg.car_params.static_tyre_load_n
    clear = cfg.damper.bump_clearance_m
    aw, ty, tr = [], [], []
    act = np.array([lo], np.float32)
    for s in seeds:
        env.reset(seed=int(s))
        done = False
        while not done:
            _, _, term, trunc, info = env.step(act)
            aw.append(info["weighted_body_acceleration_m_s2"] ** 2)
            ty.append((info["tyre_force_dynamic_n"] / f_st) ** 2)
            tr.append((info["deflection_m"] / clear) ** 2)
            done = term or trunc
    return {"awk_sq_m2_s4": float(np.mean(aw)), "tyre_load_ratio_sq": float(np.mean(ty)),
            "travel_ratio_sq": float(np.mean(tr))}


def _series_figures(series: dict[str, np.ndarray], f_static: float, dt: float
                    ) -> tuple[float, float, float]:
    dur = series["t_s"].size * dt
    ret = float(np.sum(series["reward"])) / dur
    awk = float(np.sqrt(np.mean(series["weighted_body_acceleration_m_s2"] ** 2)))
    tyre = float(np.sqrt(np.mean((series["tyre_force_dynamic_n"] / f_static) ** 2)))
    return ret, awk, tyre


def measure(env_id: str, seeds: Sequence[int], processes: int | None = None,
            grid_a: Sequence[float] | None = None) -> dict[str, Any]:
    """Reference figures of one preset on ``seeds`` (module docstring).

    Parameters
    ----------
    env_id : str
        The preset's env id.
    seeds : sequence of int
        Road seeds, one episode each.
    processes : int, optional
        Worker processes of the harness.
    grid_a : sequence of float, optional
        Constant currents searched for the best constant [A]; default the valve's range
        in 0.1 A steps.

    Returns
    -------
    dict
        ``seeds``, ``best_constant_a`` (best return) and ``best_constant_comfort_a``
        (lowest Wk RMS) [A], ``returns_per_s``, ``awk_rms_m_s2`` and
        ``tyre_load_rms_ratio`` per reference, ``passive_curve`` (every grid current) and
        ``failures``.
    """
    sc = scenario_for(env_id)
    env = sc.make_env()
    lo, hi = env.current_range_a
    f_st = env.config.car_params.static_tyre_load_n
    dt = env.dt
    grid = list(grid_a) if grid_a is not None else [
        round(x, 3) for x in np.arange(lo, hi + 1e-9, 0.1)]
    passive = {f"passive_{i:.2f}A": PassiveConstant(float(i), name=f"passive_{i:.2f}A")
               for i in grid}
    laws = compare_controllers(REFERENCE_LAWS)
    res = evaluate({**passive, **laws}, sc, list(seeds), processes=processes)
    fig: dict[str, tuple[float, float, float]] = {}
    for name in [*passive, *laws]:
        vals = [_series_figures(res.series[(name, sc.name, int(s))], f_st, dt)
                for s in seeds if (name, sc.name, int(s)) in res.series]
        fig[name] = tuple(float(np.mean([v[k] for v in vals])) if vals else math.nan
                          for k in range(3))
    best = max(passive, key=lambda n: fig[n][0])
    best_comfort = min(passive, key=lambda n: fig[n][1])
    order = {"passive_softest": f"passive_{grid[0]:.2f}A",
             "best_constant": best, "best_constant_comfort": best_comfort,
             "passive_hardest": "passive_hardest",
             **{n: n for n in REFERENCE_LAWS if n != "passive_hardest"}}
    return {
        "seeds": [int(s) for s in seeds],
        "best_constant_a": float(best.split("_")[1][:-1]),
        "best_constant_comfort_a": float(best_comfort.split("_")[1][:-1]),
        "returns_per_s": {k: fig[v][0] for k, v in order.items()},
        "awk_rms_m_s2": {k: fig[v][1] for k, v in order.items()},
        "tyre_load_rms_ratio": {k: fig[v][2] for k, v in order.items()},
        "passive_curve": {n: {"return_per_s": fig[n][0], "awk_rms_m_s2": fig[n][1],
                              "tyre_load_rms_ratio": fig[n][2]} for n in passive},
        "failures": [f.error for f in res.failures],
    }


def reference_for(env_id: str, seeds: Sequence[int], env_kwargs: Any = None,
                  path: Path = REFERENCE_FILE) -> dict[str, Any] | None:
    """The stored reference of ``env_id`` on exactly ``seeds`` (the test or the validation
    roads).

    Parameters
    ----------
    env_id : str
        The preset's env id.
    seeds : sequence of int
        The road seeds the figures must have been measured on.
    env_kwargs : mapping, optional
        A run's environment overrides; any makes the result None.
    path : Path
        The reference file (default :data:`REFERENCE_FILE`).

    Returns
    -------
    dict or None
        :func:`measure`'s figures; None if absent (or the file unreadable), measured on
        other roads, or if ``env_kwargs`` change the preset (then the figures belong to
        another environment).
    """
    if env_kwargs:
        return None
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    for ref in data.get("presets", {}).get(env_id, {}).values():
        if isinstance(ref, dict) and list(ref.get("seeds", [])) == list(seeds):
            return ref
    return None


def markdown(results: dict[str, dict[str, Any]]) -> str:
    """One table per measure: rows the references, columns the presets.

    Parameters
    ----------
    results : dict
        Env id -> :func:`measure`'s figures.

    Returns
    -------
    str
        Markdown tables of return per second, Wk RMS and RMS F_dyn / F_static.
    """
    ids = list(results)
    names = list(next(iter(results.values()))["returns_per_s"])
    short = [i.split("-")[1] for i in ids]
    out = []
    for key, title, fmt in (("returns_per_s", "return per second", "{:+.3f}"),
                            ("awk_rms_m_s2", "Wk RMS [m/s^2]", "{:.3f}"),
                            ("tyre_load_rms_ratio", "RMS F_dyn / F_static", "{:.3f}")):
        out += [f"| {title} | " + " | ".join(short) + " |", "|---" * (len(ids) + 1) + "|"]
        for n in names:
            label = n
            if n == "best_constant":
                label += " (" + ", ".join(f"{results[i]['best_constant_a']:.1f} A"
                                          for i in ids) + ")"
            out.append(f"| {label} | " + " | ".join(fmt.format(results[i][key][n])
                                                    for i in ids) + " |")
        out.append("")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m training.reference_returns [--write] [--calibrate] [--seeds N]``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    p = argparse.ArgumentParser(prog="python -m training.reference_returns",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=len(TEST_SEEDS),
                   help=f"test roads (default {len(TEST_SEEDS)}, the ces-train test set)")
    p.add_argument("--tasks", nargs="+", default=list(TASK_IDS), choices=list(TASK_IDS))
    p.add_argument("--processes", type=int, default=None)
    p.add_argument("--write", action="store_true",
                   help=f"store the figures in {REFERENCE_FILE.relative_to(Path.cwd())}"
                   if REFERENCE_FILE.is_relative_to(Path.cwd()) else "store the figures")
    p.add_argument("--calibrate", action="store_true",
                   help="re-measure the softest setting's costs (ces_env.env.presets)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    if args.calibrate:
        c = calibrate()
        print("softest costs (map, 5 ms, class C at 20 m/s, road seeds "
              f"{CALIBRATION_SEEDS[0]}-{CALIBRATION_SEEDS[-1]}):")
        for k, v in c.items():
            shipped = getattr(SOFTEST_COSTS, k)
            print(f"  {k} = {v:.5g}   (shipped {shipped:.5g}, {100 * (v / shipped - 1):+.1f} %)")
        print(f"paste into ces_env/presets.py SOFTEST_COSTS; {time.perf_counter() - t0:.1f} s")
        return 0
    seeds = held_out_seeds(args.seeds)
    results, validation = {}, {}
    for task in args.tasks:
        env_id = TASK_IDS[task]
        results[env_id] = measure(env_id, seeds, args.processes)
        validation[env_id] = measure(env_id, VALIDATION_SEEDS, args.processes)
        print(f"{env_id}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    print(f"Test roads {seeds[0]}-{seeds[-1]}:\n")
    print(markdown(results))
    print(f"Validation roads {VALIDATION_SEEDS[0]}-{VALIDATION_SEEDS[-1]} (what the "
          "learning curves show), return per second:\n")
    print(markdown(validation).split("\n\n")[0] + "\n")
    if args.write:
        data = {"command": "python -m training.reference_returns --write"
                           + (f" --seeds {args.seeds}" if args.seeds != len(TEST_SEEDS) else ""),
                "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "git_revision": git_revision(),
                "note": "per second of driving, one episode per test road; laws with the "
                        "gains tuned at 1 ms (controllers/data/tuned_gains.json), played at "
                        "the preset's period; oracle laws read true states",
                "presets": {i: {"test": results[i], "validation": validation[i]}
                            for i in results}}
        REFERENCE_FILE.parent.mkdir(exist_ok=True)
        REFERENCE_FILE.write_text(json.dumps(data, indent=1) + "\n")
        print(f"wrote {REFERENCE_FILE}", file=sys.stderr)
    print(f"wall time {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
