"""A trained full-car agent as a full-car law: bundles in the full-car harness.

:class:`FullCarAgentLaw` plays a ``ces-train`` bundle trained on the full car
(``ces_env/SemiActiveFullCar-v1``) wherever a :class:`controllers.full_car.FullCarLaw`
runs: :func:`controllers.full_car_eval.run_law` and :func:`~controllers.full_car_eval.
evaluate_full_car`, ``ces-bench --full-car --agent PATH`` and
``benchmarks/full_car_goal.py --agent PATH``.  It plays the agent the way it was trained:

* the observation is the environment's, read off the harness's
  :class:`~ces_env.physics.full_car_system.FullCarSystem` by the environment's own sensor
  code (:class:`ces_env.env.full_car_batch.FullCarSensors`, built from the bundle's
  configuration: the same accelerometer geometry, rate filter, noise and ranges), not
  the laws' oracle measurements;
* it decides every ``control_period_s`` of the bundle (5 ms by default) and holds its
  four currents in between when the harness's period is shorter (it must divide the
  agent's; :func:`controllers.base.decision_hold_steps`);
* observations normalised with the bundle's frozen statistics, actions mapped by the
  environment's mapping (:func:`ces_env.env.full_car.corner_currents`);
* the cars start at the environment's initial current (mid-range by default).

Sensor noise, when the bundle's configuration has any, is drawn from
``numpy.random.default_rng(noise_seed + j)`` for car j (the harness has no env
generators).  Loading the model needs stable-baselines3 (the ``rl`` extra).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import decision_hold_steps
from controllers.full_car import FullCarLaw


class FullCarAgentLaw(FullCarLaw):
    """A full-car bundle as a :class:`~controllers.full_car.FullCarLaw` (module docstring).

    Parameters
    ----------
    bundle : controllers.agent.AgentBundle
        From :func:`controllers.agent.load_bundle`; its env id must be the full car.
    name : str, optional
        Label in the tables; default the bundle's name.
    deterministic : bool
        The policy's mean action (True) or a sample.
    noise_seed : int
        Seed of car j's sensor noise is ``noise_seed + j`` (only if the bundle's sensors
        are noisy).

    Raises
    ------
    ValueError
        A bundle not trained on the full car.
    """

    label = "agent"

    def __init__(self, bundle: Any, name: str | None = None, deterministic: bool = True,
                 noise_seed: int = 0) -> None:
        from ces_env import FULL_CAR_ENV_ID, current_id

        env_id = str(bundle.manifest["env"]["id"]).removeprefix("ces_env:")
        if current_id(env_id) != FULL_CAR_ENV_ID:  # a v0 bundle plays on v1
            raise ValueError(f"{bundle.path}: trained on {env_id!r}, not the full car "
                             f"{FULL_CAR_ENV_ID!r}: play it with controllers.load_agent")
        super().__init__(name or bundle.name)
        self.bundle = bundle
        self.deterministic = bool(deterministic)
        self.noise_seed = int(noise_seed)
        self.config = self._config()
        self.hold_steps = 1
        self._sensors: Any = None
        self._plant: Any = None
        self._k = 0
        self._held: np.ndarray | None = None
        self._obs: np.ndarray | None = None
        self._rngs: list[np.random.Generator] = []

    def _config(self):
        """The bundle's environment configuration (its kwargs on the defaults)."""
        from ces_env.env.full_car_config import FullCarConfig

        return FullCarConfig.from_arguments(None, dict(self.bundle.manifest["env"]["kwargs"]))

    def _setup(self, plant: Any) -> None:
        from ces_env.env.full_car_batch import FullCarSensors

        if plant.car != self.config.car:
            raise ValueError(f"{self.name}: the harness's car is not the bundle's (trained on "
                             f"{self.config.car}); give run_law the bundle's car")
        if plant.fidelity != self.config.fidelity:
            raise ValueError(f"{self.name}: trained at the {self.config.fidelity!r} fidelity, "
                             f"the harness runs {plant.fidelity!r}: give the scenario the "
                             "bundle's fidelity")
        dt = float(plant.dt)
        self.hold_steps = decision_hold_steps(self.bundle.control_period_s, dt, self.name)
        self._plant = plant
        self._sensors = FullCarSensors(self.config, plant.n_envs, self.current_range_a)
        self._obs = np.zeros((plant.n_envs, self._sensors.low.size), np.float32)

    def reset(self) -> None:
        """Start the episodes: the next call reads the sensors' first (reset) reading."""
        self._k = 0
        self._held = None
        n = 0 if self._plant is None else self._plant.n_envs
        self._rngs = [np.random.default_rng(self.noise_seed + j) for j in range(n)]

    @property
    def initial_current_a(self) -> float:
        """The environment's initial current [A] (its configuration's, else mid-range)."""
        lo, hi = self.current_range_a
        i0 = self.config.initial_current_a
        return 0.5 * (lo + hi) if i0 is None else float(i0)

    def currents(self, m: Mapping[str, Any]) -> np.ndarray:
        """The four corner currents [A] of every car: a new decision every
        ``hold_steps`` calls, the held one in between.

        Parameters
        ----------
        m : mapping of str to array_like
            The harness's measurements; only ``lateral_acceleration_m_s2`` and
            ``longitudinal_acceleration_m_s2`` are read (the ESC channels), the rest of
            the observation comes off the bound system.

        Returns
        -------
        ndarray (N, 4)
        """
        from ces_env.env.full_car import corner_currents

        if self._sensors is None:
            raise RuntimeError(f"{self.name}: call bind(system) before use")
        if self._k % self.hold_steps == 0:
            n = self._plant.n_envs
            rows = np.arange(n)
            inertial = np.column_stack((
                np.broadcast_to(np.asarray(m.get("lateral_acceleration_m_s2", 0.0), float),
                                (n,)),
                np.broadcast_to(np.asarray(m.get("longitudinal_acceleration_m_s2", 0.0),
                                           float), (n,))))
            finite = self._sensors.observe(self._plant, rows, self._rngs, inertial,
                                           self._k == 0, self._obs)
            if not finite.all():
                raise RuntimeError(f"{self.name}: non-finite sensor reading of car(s) "
                                   f"{np.flatnonzero(~finite).tolist()}")
            x = self._obs
            if self.bundle.normaliser is not None:
                x = np.asarray(self.bundle.normaliser.normalize_obs(x), np.float32)
            act, _ = self.bundle.model.predict(x, deterministic=self.deterministic)
            self._held = corner_currents(np.asarray(act, np.float32).reshape(n, 4), n,
                                         self.bundle.action_mode, self.current_range_a)
        self._k += 1
        return self._held.copy()

    def describe(self) -> dict[str, Any]:
        """The agent's identity, for the report.

        Returns
        -------
        dict
            Name, class, bundle path, algorithm, decision period [s] and which model.
        """
        return {"name": self.name, "law": type(self).__name__,
                "bundle": str(self.bundle.path), "algo": self.bundle.algo,
                "control_period_s": self.bundle.control_period_s,
                "which": self.bundle.which}


def load_full_car_agent(path: str | Path, name: str | None = None, which: str = "best",
                        deterministic: bool = True) -> FullCarAgentLaw:
    """A full-car bundle as a full-car law (:class:`FullCarAgentLaw`).

    Parameters
    ----------
    path, name, which, deterministic
        As for :func:`controllers.agent.load_agent`: the bundle directory (of
        ``ces-train train --env-id ces_env/SemiActiveFullCar-v1``), the table label
        (default the bundle's name), ``"best"`` or ``"final"`` model, mean action or a
        sample.

    Returns
    -------
    FullCarAgentLaw
    """
    from controllers.agent import load_bundle

    return FullCarAgentLaw(load_bundle(path, which), name=name, deterministic=deterministic)
