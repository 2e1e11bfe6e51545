"""RL task presets: the environment configured for learning, registered beside the default.

Importing :mod:`ces_env` registers, beside ``ces_env/SemiActiveQuarterCar-v1``:

===============================================  ==============================================
id                                               objective (shares of the softest's cost)
===============================================  ==============================================
``ces_env/SemiActiveQuarterCar-Comfort-v1``      comfort 0.80, road holding 0.15, travel 0.05
``ces_env/SemiActiveQuarterCar-RoadHolding-v1``  comfort 0.15, road holding 0.80, travel 0.05
``ces_env/SemiActiveQuarterCar-Balanced-v1``     comfort 0.475, road holding 0.475, travel 0.05
===============================================  ==============================================

Every preset is the default environment (production sensors, Box(-1, 1) action) with:

* ``fidelity="map"``: the steady valve map with the identified 8.2 ms lag, the fast
  fidelity (about twice as fast as ``dynamic`` per step) whose closed-loop figures agree
  with ``dynamic`` within 0.5-5.5 % (README, *Three fidelities*); agents are trained
  here and evaluated on ``dynamic`` (``ces-train evaluate``).
* ``control_period_s = 5 ms`` (:data:`TASK_CONTROL_PERIOD_S`).  Why 5 ms: holding a
  command costs the laws their semi-active gain once the hold approaches the valve's own
  lag (8.2 ms).  Measured on ``map``, class C at 20 m/s, seeds 0-2, 10 s, oracle mode,
  the gains tuned at 1 ms, Wk RMS relative to passive softest: tuned skyhook -9.8 % at
  1 ms, -7.7 % at 5 ms, -1.8 % at 10 ms; clipped LQR -10.4 %, -7.3 %, -2.4 %.  A 10 ms
  period (the one the issue's first user tried) leaves too little to beat the best
  constant current by 5 %; 5 ms keeps 70-80 % of the 1 ms gain with a fifth of the
  decisions (and of the learner's updates per simulated second), and is a rate a CES
  ECU can run at.  Agents are played at any scenario period that divides 5 ms (1 ms in
  production), holding their action between decisions (:func:`controllers.load_agent`).
* ``episode_duration_s = 5 s`` (1000 decisions; 100 m of ISO 8608 class C road at
  20 m/s: about six body-mode periods, long enough for the longest ISO wavelength).
* a reward normalised per second (:attr:`ces_env.env.config.RewardConfig.per_second`):
  each term is ``share x cost / (the softest setting's mean cost)``, so passive softest
  (0.3 A) scores about -1 per second of driving, whatever the control period.  The
  softest's mean costs (:data:`SOFTEST_COSTS`) were measured on the preset's road by
  ``python -m training.reference_returns --calibrate``.  End-stop contact costs
  :data:`END_STOP_WEIGHT_PER_S` per second in contact, the solenoid
  :data:`EFFORT_WEIGHT_PER_S` per second at full current.

The normalisation holds on the preset's road (class C at 20 m/s); overrides (another
road, car, period) keep the same weights, so there the softest scores what it scores
(about -4 per second on class D: its costs grow with the road's Gd(n0)).  Reference
returns of passive softest, the best constant current and skyhook on each preset are in
``docs/training.md`` (measured by ``python -m training.reference_returns``).

Overrides merge recursively (:meth:`ces_env.env.config.EnvConfig.replace`):
``gym.make("ces_env/SemiActiveQuarterCar-Comfort-v1", reward={"travel_weight": 0.2})``
changes one weight and keeps the preset's others.  Gymnasium's own registration
``kwargs`` would be a shallow ``dict.update`` (the highway-env trap), so the presets are
registered through :func:`make_task_env`, which does the merge.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator

from ces_env import DEPRECATED_IDS, TASK_IDS, current_id
from ces_env.env.config import EnvConfig, RewardConfig
from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv

#: Control period of the presets [s] (module docstring: why 5 ms).
TASK_CONTROL_PERIOD_S = 5.0e-3
#: Episode length of the presets [s].
TASK_EPISODE_S = 5.0
#: Valve fidelity the presets train on.
TASK_FIDELITY = "map"
#: The presets' road: ISO 8608 class C at 20 m/s (the default scenario's).
TASK_ROAD: dict[str, Any] = {"kind": "iso8608", "road_class": "C", "speed_m_s": 20.0}
#: Cost of a second with an end stop in contact, in seconds of the softest's total cost.
END_STOP_WEIGHT_PER_S = 2.0
#: Cost of a second at full current, ``(i / i_max)^2`` per second [1/s].
EFFORT_WEIGHT_PER_S = 0.01


@dataclass(frozen=True)
class SoftestCosts:
    """Mean per-step costs of passive softest (0.3 A) on the presets' road.

    Attributes
    ----------
    awk_sq_m2_s4 : float
        Mean of the squared Wk-weighted body acceleration (the env's online filter)
        [(m/s^2)^2].
    tyre_load_ratio_sq : float
        Mean of ``(F_dyn / F_static)^2`` [-].
    travel_ratio_sq : float
        Mean of ``(deflection / bump_clearance)^2`` [-], deflection from the static height.
    """

    awk_sq_m2_s4: float
    tyre_load_ratio_sq: float
    travel_ratio_sq: float


#: [measured: ``python -m training.reference_returns --calibrate``: map, 5 ms, class C
#: at 20 m/s, 5 s episodes, road seeds 100-139, after the issue 9 calibration].
SOFTEST_COSTS = SoftestCosts(awk_sq_m2_s4=0.6412, tyre_load_ratio_sq=0.1489,
                             travel_ratio_sq=0.1203)


@dataclass(frozen=True)
class TaskPreset:
    """One RL task: the shares of the reward terms at the softest setting.

    Attributes
    ----------
    name : str
        The id's task part (``ces_env/SemiActiveQuarterCar-<name>-v1``).
    comfort_share, road_holding_share, travel_share : float
        Each term's share of the softest setting's cost rate (they sum to 1).
    description : str
        One line for listings.
    """

    name: str
    comfort_share: float
    road_holding_share: float
    travel_share: float
    description: str

    @property
    def env_id(self) -> str:
        """The registered id."""
        return TASK_IDS[self.name]

    def reward(self, softest: SoftestCosts = SOFTEST_COSTS) -> RewardConfig:
        """The preset's reward: per second, each term ``share x cost / softest cost``.

        Parameters
        ----------
        softest : SoftestCosts
            The costs of passive softest that normalise the terms.

        Returns
        -------
        RewardConfig
        """
        return RewardConfig(
            comfort_weight=self.comfort_share,
            comfort_ref_m_s2=math.sqrt(softest.awk_sq_m2_s4),
            road_holding_weight=self.road_holding_share / softest.tyre_load_ratio_sq,
            travel_weight=self.travel_share / softest.travel_ratio_sq,
            end_stop_weight=END_STOP_WEIGHT_PER_S, effort_weight=EFFORT_WEIGHT_PER_S,
            per_second=True)

    def config(self, **overrides: Any) -> EnvConfig:
        """The preset's :class:`EnvConfig`, ``overrides`` merged recursively.

        Parameters
        ----------
        **overrides
            :class:`EnvConfig` fields, nested ones as dicts; an unknown name raises
            ValidationError.

        Returns
        -------
        EnvConfig
        """
        cfg = EnvConfig(fidelity=TASK_FIDELITY, control_period_s=TASK_CONTROL_PERIOD_S,
                        episode_duration_s=TASK_EPISODE_S, reward=self.reward()
                        ).replace(road=dict(TASK_ROAD))
        return cfg.replace(**overrides) if overrides else cfg


#: The presets by name.
TASKS: dict[str, TaskPreset] = {p.name: p for p in (
    TaskPreset("Comfort", 0.80, 0.15, 0.05,
               "ride comfort (ISO 2631-1 Wk), tyre load and travel held in check"),
    TaskPreset("RoadHolding", 0.15, 0.80, 0.05,
               "road holding (dynamic tyre load), comfort and travel held in check"),
    TaskPreset("Balanced", 0.475, 0.475, 0.05, "comfort and road holding weighed alike"),
)}
assert tuple(TASKS) == tuple(TASK_IDS), "ces_env.TASK_IDS and TASKS must list the same tasks"


def task_preset(name_or_id: str) -> TaskPreset:
    """The preset of a task name or env id.

    Parameters
    ----------
    name_or_id : str
        A task name (``"Comfort"``) or its env id, optionally ``ces_env:``-prefixed; a
        deprecated id (:data:`ces_env.DEPRECATED_IDS`) stands for its current one.

    Returns
    -------
    TaskPreset

    Raises
    ------
    ValueError
        Not a task preset; the message lists them.
    """
    key = current_id(name_or_id)
    for p in TASKS.values():
        if key in (p.name, p.env_id):
            return p
    raise ValueError(f"{name_or_id!r} is not a task preset; known: "
                     f"{[p.env_id for p in TASKS.values()]}")


def make_task_env(task: str, render_mode: str | None = None, **overrides: Any):
    """The registered entry point of the presets: a :class:`SemiActiveQuarterCarEnv`.

    Parameters
    ----------
    task : str
        A key of :data:`TASKS`.
    render_mode : str, optional
        As for the environment.
    **overrides
        :class:`EnvConfig` fields, nested ones as dicts, merged into the preset.
    """
    return SemiActiveQuarterCarEnv(task_preset(task).config(**overrides),
                                   render_mode=render_mode)


def make_task_vector_env(num_envs: int = 1, task: str = "Comfort", **overrides: Any):
    """The registered vector entry point: :class:`SemiActiveQuarterCarVectorEnv`.

    Parameters
    ----------
    num_envs : int
        Cars in the batch.
    task : str
        A key of :data:`TASKS`.
    **overrides
        :class:`EnvConfig` fields, nested ones as dicts, merged into the preset.
    """
    return SemiActiveQuarterCarVectorEnv(num_envs, task_preset(task).config(**overrides))


#: The deprecated ids already warned about in this process (one FutureWarning each).
_WARNED: set[str] = set()


def resolve_id(env_id: str) -> str:
    """``env_id`` as the id to use, warning once per process when it is deprecated.

    Parameters
    ----------
    env_id : str
        An env id, optionally ``ces_env:``-prefixed.

    Returns
    -------
    str
        :func:`ces_env.current_id` of it; a deprecated id (:data:`ces_env.DEPRECATED_IDS`)
        warns a ``FutureWarning`` naming the id to use, the first time in the process.
    """
    bare = env_id.removeprefix("ces_env:")
    new = current_id(bare)
    if bare in DEPRECATED_IDS and bare not in _WARNED:
        _WARNED.add(bare)
        warnings.warn(f"the env id {bare!r} is deprecated: use {new!r}, which makes the "
                      "same environment (the -v0 ids name no behaviour of their own; "
                      "docs/changelog.md)", FutureWarning, stacklevel=3)
    return new


def make_deprecated_env(deprecated_id: str, **kwargs: Any):
    """The registered entry point of a deprecated id: its current id's environment.

    Parameters
    ----------
    deprecated_id : str
        A key of :data:`ces_env.DEPRECATED_IDS` (set by the registration).
    **kwargs
        What ``gymnasium.make`` passes on (``render_mode``, config overrides).

    Returns
    -------
    SemiActiveQuarterCarEnv
        What the current id's entry point makes with the same arguments (warns a
        ``FutureWarning`` naming that id, once per process).
    """
    spec = gym.spec(resolve_id(deprecated_id))
    return load_env_creator(spec.entry_point)(**{**spec.kwargs, **kwargs})


def make_deprecated_vector_env(num_envs: int = 1, deprecated_id: str = "", **kwargs: Any):
    """The registered vector entry point of a deprecated id (as :func:`make_deprecated_env`).

    Parameters
    ----------
    num_envs : int
        Cars in the batch.
    deprecated_id : str
        A key of :data:`ces_env.DEPRECATED_IDS`.
    **kwargs
        Config overrides.

    Returns
    -------
    SemiActiveQuarterCarVectorEnv
    """
    spec = gym.spec(resolve_id(deprecated_id))
    return load_env_creator(spec.vector_entry_point)(num_envs=num_envs,
                                                     **{**spec.kwargs, **kwargs})
