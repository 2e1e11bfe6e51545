"""Each road's best constant current and its costs: the yardstick of the road-relative reward.

The goal of issue 10 is relative to *each road's* best constant current (the constant
current with the lowest Wk-weighted comfort on that road): at least 5 % better comfort
with at most 2 % more RMS dynamic tyre load.  :class:`training.envs.RoadRandomization`
can price an episode's comfort and tyre load relative to that yardstick on the road it
drew (``reward: {...}``, docs/training.md *Road-relative reward*); this module measures
the yardstick.

``python -m training.road_references --write`` measures it on ISO 8608 classes C and D
at 15, 17.5 and 20 m/s (the goal's roads and the road randomisation of
``training/hyperparams/road_relative/ppo.yml``), one road per seed of
:data:`REFERENCE_SEEDS` (calibration roads: never a validation or test road):

1. the best constant current is searched where the goal searches it
   (:func:`controllers.best_constant_current` on the goal's scenario: dynamic valve,
   1 ms, 10 s, first second discarded; the valve map's 0.1 A current grid), so the
   yardstick is the current the goal compares with;
2. that current's mean per-step costs ``mean(a_w^2)`` and ``mean(F_dyn^2)`` are measured
   in the training environment (the RL task presets' ``map`` fidelity at 5 ms, every
   step of each 5 s episode: the statistics the reward accumulates), so the reward
   compares the agent with that current under the same model.

The table (:data:`REFERENCE_FILE`) also keeps the goal scenario's Wk RMS and tyre load of
each best current.  ``--check`` re-measures and prints the largest relative change
(re-run ``--write`` after a physics change; a test re-measures one entry).  About 6
minutes on the project's 2-core machine.

Between the tabled speeds the costs are interpolated linearly in log(cost) against
log(speed) (an ISO 8608 road of waviness 2 is a white-noise road velocity whose level
grows in proportion to the speed, so the costs of a linear car would be a power of the
speed); outside the table a lookup raises.

The table holds for the presets' car, damper and valve (a randomised car is priced
against the nominal car's yardstick), fidelity and control period; an environment with
another fidelity or control period is refused.  Nothing here needs torch.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ces_env.common.files import atomic_write_text
from ces_env.common.provenance import git_revision
from ces_env.common.validation import choice

#: Where ``--write`` stores the table.
REFERENCE_FILE = Path(__file__).resolve().parent / "data" / "road_references.json"
#: Road seeds of the measurement (calibration roads: not validation, not test).
REFERENCE_SEEDS = tuple(range(100, 120))
#: ISO 8608 classes and speeds [m/s] of the table (the goal's roads and the road
#: randomisation of ``training/hyperparams/road_relative/ppo.yml``).
REFERENCE_CLASSES = ("C", "D")
REFERENCE_SPEEDS_M_S = (15.0, 17.5, 20.0)
#: The preset whose environment is played (all presets share the physics).
REFERENCE_TASK = "Comfort"


def _env_signature(cfg: Any) -> dict[str, Any]:
    """What the table depends on besides the road: fidelity, control period, episode."""
    return {"fidelity": cfg.fidelity, "control_period_s": float(cfg.control_period_s),
            "episode_duration_s": float(cfg.episode_duration_s)}


def _goal_scenario(road_class: str, speed_m_s: float):
    """The goal's scenario (dynamic valve, 1 ms, 10 s, first second discarded) on a road."""
    from ces_env import TASK_IDS
    from training.evaluate import goal_scenarios

    return goal_scenarios(TASK_IDS[REFERENCE_TASK],
                          roads=((f"{road_class}-{speed_m_s:g}mps", road_class,
                                  float(speed_m_s)),))[0]


def measure(classes: Sequence[str] = REFERENCE_CLASSES,
            speeds_m_s: Sequence[float] = REFERENCE_SPEEDS_M_S,
            seeds: Sequence[int] = REFERENCE_SEEDS, processes: int | None = 2,
            progress: bool = True) -> dict[str, Any]:
    """Measure the table (module docstring).

    Parameters
    ----------
    classes : sequence of str
        ISO 8608 classes.
    speeds_m_s : sequence of float
        Speeds [m/s], increasing.
    seeds : sequence of int
        Road seeds, one episode each per current.
    processes : int, optional
        Worker processes of the best-constant search (:func:`controllers.evaluate`).
    progress : bool
        A line per class and speed on stderr.

    Returns
    -------
    dict
        The table as :data:`REFERENCE_FILE` stores it: ``env`` (the training env's
        signature), ``goal_scenario`` (where the best current is searched), ``seeds``,
        ``classes`` (per class ``speeds_m_s``, ``best_current_a``,
        ``awk_sq_mean_m2_s4``, ``tyre_force_sq_mean_n2``, and the goal scenario's
        ``goal_awk_rms_m_s2`` and ``goal_tyre_load_rms_ratio`` of the best current).
    """
    from ces_env.env.presets import task_preset
    from ces_env.env.single import SemiActiveQuarterCarEnv
    from controllers import PassiveConstant, best_constant_current

    cfg = task_preset(REFERENCE_TASK).config(action_mode="amperes")
    env = SemiActiveQuarterCarEnv(cfg)
    probe = _goal_scenario(classes[0], speeds_m_s[0])
    out: dict[str, Any] = {
        "env": {"task": REFERENCE_TASK, **_env_signature(cfg)},
        "goal_scenario": {"fidelity": probe.fidelity,
                          "control_period_s": float(probe.make_env().dt),
                          "duration_s": float(probe.duration_s),
                          "discard_s": float(probe.discard_s)},
        "seeds": [int(s) for s in seeds], "classes": {}}
    for cls in classes:
        rows: dict[str, list] = {"speeds_m_s": [float(v) for v in speeds_m_s],
                                 "best_current_a": [], "awk_sq_mean_m2_s4": [],
                                 "tyre_force_sq_mean_n2": [], "goal_awk_rms_m_s2": [],
                                 "goal_tyre_load_rms_ratio": []}
        for speed in speeds_m_s:
            t0 = time.perf_counter()
            best, tab = best_constant_current(_goal_scenario(cls, speed), list(seeds),
                                              processes=processes)
            name = PassiveConstant(best).name
            act = np.array([best], np.float32)
            a_sum = f_sum = 0.0
            n = 0
            for s in seeds:
                env.reset(seed=int(s), options={"road_class": cls, "speed_m_s": float(speed)})
                done = False
                while not done:
                    _, _, term, trunc, info = env.step(act)
                    a_sum += info["weighted_body_acceleration_m_s2"] ** 2
                    f_sum += info["tyre_force_dynamic_n"] ** 2
                    n += 1
                    done = term or trunc
            rows["best_current_a"].append(best)
            rows["awk_sq_mean_m2_s4"].append(a_sum / n)
            rows["tyre_force_sq_mean_n2"].append(f_sum / n)
            rows["goal_awk_rms_m_s2"].append(tab.value("awk_rms_m_s2", controller=name))
            rows["goal_tyre_load_rms_ratio"].append(
                tab.value("tyre_load_rms_ratio", controller=name))
            if progress:
                print(f"class {cls} at {speed:g} m/s: best constant {best:.2f} A "
                      f"(goal scenario Wk RMS {rows['goal_awk_rms_m_s2'][-1]:.3f} m/s^2); "
                      f"training env Wk RMS {math.sqrt(a_sum / n):.3f} m/s^2, F_dyn RMS "
                      f"{math.sqrt(f_sum / n):.0f} N ({time.perf_counter() - t0:.1f} s)",
                      file=sys.stderr, flush=True)
        out["classes"][cls] = rows
    return out


@dataclass(frozen=True)
class RoadReference:
    """The yardstick of one road: its comfort-best constant current and that current's
    mean per-step costs.

    Attributes
    ----------
    best_current_a : float
        The comfort-best constant current [A] (nearest tabled speed).
    awk_sq_mean_m2_s4 : float
        ``mean(a_w^2)`` of that current [m^2/s^4].
    tyre_force_sq_mean_n2 : float
        ``mean(F_dyn^2)`` of that current [N^2].
    """

    best_current_a: float
    awk_sq_mean_m2_s4: float
    tyre_force_sq_mean_n2: float


class RoadReferences:
    """The table of :data:`REFERENCE_FILE`, looked up by class and speed.

    Parameters
    ----------
    table : dict, optional
        A table as :func:`measure` returns it; default the shipped file.

    Raises
    ------
    FileNotFoundError
        No table given and the shipped file is missing (``python -m
        training.road_references --write`` makes it).
    """

    def __init__(self, table: dict[str, Any] | None = None) -> None:
        if table is None:
            table = json.loads(REFERENCE_FILE.read_text())
        self.table = table
        self.env = dict(table["env"])

    def check_env(self, cfg: Any) -> None:
        """Refuse an environment configuration the table was not measured on.

        Parameters
        ----------
        cfg : ces_env.env.config.EnvConfig
            The configuration of the environment to be priced.

        Raises
        ------
        ValueError
            Its fidelity or control period differs from the table's (naming the field and
            both values).  The episode length is not checked: the costs are means per
            step (a shorter episode weighs the road's fade-in a little more).
        """
        # the episode length is recorded, not checked: the costs are means per step
        want = {k: v for k, v in self.env.items() if k in ("fidelity", "control_period_s")}
        have = _env_signature(cfg)
        for key, value in want.items():
            ok = (have[key] == value if isinstance(value, str)
                  else math.isclose(have[key], value, rel_tol=1e-9))
            if not ok:
                raise ValueError(f"road-relative reward: the environment's {key} = "
                                 f"{have[key]!r}, the road references ({REFERENCE_FILE.name}) "
                                 f"were measured at {value!r}; re-measure them for this "
                                 "configuration (python -m training.road_references --write)")

    def speed_range_m_s(self, road_class: str) -> tuple[float, float]:
        """The tabled speeds of a class [m/s]: (lowest, highest).

        Parameters
        ----------
        road_class : str
            An ISO 8608 class of the table.

        Returns
        -------
        tuple of float
            (lowest, highest) speed [m/s].
        """
        speeds = self._rows(road_class)["speeds_m_s"]
        return float(speeds[0]), float(speeds[-1])

    def _rows(self, road_class: str) -> dict[str, Any]:
        choice("road-relative reward: road_class", road_class, tuple(self.table["classes"]))
        return self.table["classes"][road_class]

    def lookup(self, road_class: str, speed_m_s: float) -> RoadReference:
        """The yardstick of class ``road_class`` at ``speed_m_s``.

        Parameters
        ----------
        road_class : str
            An ISO 8608 class of the table.
        speed_m_s : float
            Speed [m/s], within the class's tabled speeds.

        Returns
        -------
        RoadReference
            Costs interpolated linearly in log-log between the tabled speeds; the best
            current of the nearest tabled speed.

        Raises
        ------
        ValueError
            A class not in the table, or a speed outside its tabled range.
        """
        rows = self._rows(road_class)
        speeds = np.asarray(rows["speeds_m_s"], float)
        lo, hi = float(speeds[0]), float(speeds[-1])
        v = float(speed_m_s)
        if not (lo - 1e-9 <= v <= hi + 1e-9):
            raise ValueError(f"road-relative reward: speed_m_s = {v:g} is outside the road "
                             f"references of class {road_class} [{lo:g}, {hi:g}] m/s")
        x = np.log(speeds)

        def interp(key: str) -> float:
            return float(np.exp(np.interp(math.log(v), x, np.log(rows[key]))))

        k = int(np.argmin(np.abs(speeds - v)))
        return RoadReference(float(rows["best_current_a"][k]), interp("awk_sq_mean_m2_s4"),
                             interp("tyre_force_sq_mean_n2"))


def _relative_change(new: dict[str, Any], old: dict[str, Any]) -> float:
    worst = 0.0
    for cls, rows in old["classes"].items():
        for key in ("awk_sq_mean_m2_s4", "tyre_force_sq_mean_n2"):
            a = np.asarray(rows[key], float)
            b = np.asarray(new["classes"][cls][key], float)
            worst = max(worst, float(np.max(np.abs(b / a - 1.0))))
    return worst


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m training.road_references [--write | --check]`` (module docstring).

    Parameters
    ----------
    argv : sequence of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0, or 1 when ``--check`` finds a change above 1e-9.
    """
    p = argparse.ArgumentParser(prog="python -m training.road_references",
                                description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help=f"store the table in {REFERENCE_FILE}")
    g.add_argument("--check", action="store_true",
                   help="re-measure and compare with the shipped table")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    table = measure()
    table["git_revision"] = git_revision()
    table["wall_s"] = round(time.perf_counter() - t0, 1)
    print("| class | speed [m/s] | best constant [A] | goal scenario: Wk RMS [m/s^2], "
          "tyre load RMS / static | training env: Wk RMS [m/s^2], F_dyn RMS [N] |")
    print("|---|---|---|---|---|")
    for cls, rows in table["classes"].items():
        for k, v in enumerate(rows["speeds_m_s"]):
            print(f"| {cls} | {v:g} | {rows['best_current_a'][k]:.2f} | "
                  f"{rows['goal_awk_rms_m_s2'][k]:.3f}, "
                  f"{rows['goal_tyre_load_rms_ratio'][k]:.3f} | "
                  f"{math.sqrt(rows['awk_sq_mean_m2_s4'][k]):.3f}, "
                  f"{math.sqrt(rows['tyre_force_sq_mean_n2'][k]):.0f} |")
    if args.write:
        atomic_write_text(REFERENCE_FILE, json.dumps(table, indent=1) + "\n")
        print(f"wrote {REFERENCE_FILE}")
    if args.check:
        worst = _relative_change(table, RoadReferences().table)
        print(f"largest relative change against the shipped table: {worst:.2e}")
        return 0 if worst <= 1e-9 else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
