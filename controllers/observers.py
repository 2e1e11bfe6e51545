"""Observation wrappers for learning: what a production ECU can compute from its sensors.

A production CES car measures accelerations and the deflection, not the body velocity
that skyhook-like laws need (the road is not measured either): from one observation a
policy cannot tell the body's velocity.  :class:`EstimatorObservation` appends the body
and wheel velocity estimated by the Kalman filter of ``sensors`` mode
(:class:`controllers.estimator.QuarterCarKalmanFilter`), fed only by the body and wheel
accelerometers and the deflection sensor of the observation: still production sensors,
the same estimate the classical laws use in ``sensors`` mode.

In a hyperparameter file (rl-zoo3's key; ``ces-train`` accepts the wrappers of
:data:`OBSERVATION_WRAPPERS`)::

    env_wrapper: controllers.observers.EstimatorObservation

A bundle records the wrapper; :class:`controllers.agent.AgentController` runs the same
filter (designed for the training environment: its car, control period, road and
sensors) at the agent's decisions, so the agent sees in any scenario what it saw in
training.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ces_env.common.validation import choice
from controllers.estimator import ESTIMATOR_SENSORS, QuarterCarKalmanFilter

#: The wrappers ``ces-train`` accepts as ``env_wrapper`` (dotted class names).
OBSERVATION_WRAPPERS = ("controllers.observers.EstimatorObservation",)


class EstimatorObservation(gym.Wrapper):
    """The observation plus the Kalman filter's body and wheel velocity estimates.

    Parameters
    ----------
    env : gymnasium.Env
        A ``ces_env`` environment whose observation holds ``body_acceleration``,
        ``wheel_acceleration`` and ``deflection``.

    Attributes
    ----------
    filter : QuarterCarKalmanFilter
        Designed by :meth:`QuarterCarKalmanFilter.from_env` (the env's car, control
        period, configured road and sensor noise, the valve map's force span and lag).
    observation_names : tuple of str
        The env's, then ``body_velocity_estimate`` [m/s], ``wheel_velocity_estimate``
        [m/s].

    Notes
    -----
    One filter update per observation (the reset observation included), in the filter's
    measurement-update form; the estimates saturate at +-5 and +-10 m/s like the
    velocity sensors of :data:`ces_env.env.config.SENSORS`.
    """

    #: Appended entries: (name, estimate key, bound [m/s]).
    ESTIMATES = (("body_velocity_estimate", "body_velocity", 5.0),
                 ("wheel_velocity_estimate", "wheel_velocity", 10.0))

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        u = env.unwrapped
        names = tuple(u.observation_names)
        missing = [s for s in ESTIMATOR_SENSORS if s not in names]
        if missing:
            raise ValueError(f"EstimatorObservation needs the sensors {missing}, which the "
                             f"observation {names} lacks")
        self._idx = [names.index(s) for s in ESTIMATOR_SENSORS]
        self.filter = QuarterCarKalmanFilter.from_env(u)
        self.observation_names = names + tuple(n for n, _, _ in self.ESTIMATES)
        base = env.observation_space
        bound = np.array([b for _, _, b in self.ESTIMATES], np.float32)
        self.observation_space = spaces.Box(np.concatenate([base.low, -bound]),
                                            np.concatenate([base.high, bound]),
                                            dtype=np.float32)

    def start(self, obs) -> np.ndarray:
        """Reset the filter at an episode's first observation; the augmented observation.

        Parameters
        ----------
        obs : array_like
            The env's reset observation (its ``deflection`` starts the filter).

        Returns
        -------
        numpy.ndarray
            As :meth:`augment`.
        """
        self.filter.reset(float(obs[self._idx[2]]))
        return self.augment(obs)

    def augment(self, obs) -> np.ndarray:
        """One filter update with ``obs``'s sensors; ``obs`` with the estimates appended.

        Parameters
        ----------
        obs : array_like
            The env's observation.

        Returns
        -------
        numpy.ndarray
            float32, ``obs`` then the estimates of :attr:`ESTIMATES` [m/s], each clipped
            to its bound.
        """
        e = self.filter.update(*(float(obs[k]) for k in self._idx))
        extra = [min(max(e[key], -b), b) for _, key, b in self.ESTIMATES]
        return np.concatenate([np.asarray(obs, np.float32), np.array(extra, np.float32)])

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self.start(obs), info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return self.augment(obs), r, term, trunc, info


def wrapper_class(name: str) -> type[gym.Wrapper]:
    """The class of one of :data:`OBSERVATION_WRAPPERS`.

    Parameters
    ----------
    name : str
        The dotted class name (as in a bundle's manifest or ``env_wrapper``).

    Returns
    -------
    type
        The wrapper class.

    Raises
    ------
    ValueError
        Not one of them.
    """
    choice("env_wrapper", name, tuple(OBSERVATION_WRAPPERS))
    return EstimatorObservation
