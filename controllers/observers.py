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

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ces_env.common.validation import choice
from controllers.estimator import ESTIMATOR_SENSORS, QuarterCarKalmanFilter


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

    #: What the wrapper adds to the sensors, in words (the bundles' ``observes`` label).
    ADDS = "Kalman velocity estimates"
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
    choice("env_wrapper", name, OBSERVATION_WRAPPERS)
    return WRAPPER_CLASSES[name]


class RoughnessObservation(EstimatorObservation):
    """:class:`EstimatorObservation` plus the wheel accelerometer's running RMS.

    How rough the road is decides the best trade-off between comfort and tyre load (a
    skyhook-like law on a smooth road, more groundhook on a rough one: docs/training.md),
    and one frame of the sensors does not tell it.  The running RMS of the wheel
    accelerometer does, from a production sensor: road-adaptive semi-active
    controllers estimate the road class from the unsprung acceleration in the same way
    (e.g. Savaresi, Poussot-Vassal, Spelta, Sename and Dugard, *Semi-Active
    Suspension Control Design for Vehicles*, Butterworth-Heinemann 2010, ch. 6).

    The mean square is an exponential moving average over :attr:`TIME_CONSTANT_S`,
    ``m_k = m_{k-1} + b (a_k^2 - m_{k-1})`` with ``b = dt / TIME_CONSTANT_S`` (``dt`` the
    environment's control period), bias-corrected as ``m_k / (1 - (1 - b)^k)`` so that it
    is the weighted mean of the samples seen so far from the first observation of an
    episode on (``k`` counts the observations, the reset observation included); its
    square root is appended, clipped to the accelerometer's range.

    Parameters
    ----------
    env : gymnasium.Env
        As for :class:`EstimatorObservation`.

    Attributes
    ----------
    observation_names : tuple of str
        :class:`EstimatorObservation`'s, then ``wheel_acceleration_rms`` [m/s^2].
    """

    ADDS = "Kalman velocity estimates + wheel acceleration RMS"
    #: Time constant of the running mean square [s] [est: five periods of the 1 Hz body
    #: mode, ten of the wheel hop].
    TIME_CONSTANT_S = 1.0

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        names = tuple(env.unwrapped.observation_names)
        self._wheel = names.index("wheel_acceleration")
        self._beta = float(env.unwrapped.dt) / self.TIME_CONSTANT_S
        self._bound = float(env.observation_space.high[self._wheel])
        self.observation_names = self.observation_names + ("wheel_acceleration_rms",)
        base = self.observation_space
        self.observation_space = spaces.Box(np.append(base.low, np.float32(0.0)),
                                            np.append(base.high, np.float32(self._bound)),
                                            dtype=np.float32)
        self._mean_sq = 0.0
        self._count = 0

    def start(self, obs) -> np.ndarray:
        """Reset the filter and the running RMS at an episode's first observation.

        Parameters
        ----------
        obs : array_like
            The env's reset observation.

        Returns
        -------
        numpy.ndarray
            As :meth:`augment`.
        """
        self._mean_sq = 0.0
        self._count = 0
        return super().start(obs)

    def augment(self, obs) -> np.ndarray:
        """:meth:`EstimatorObservation.augment`, then the running RMS updated with ``obs``.

        Parameters
        ----------
        obs : array_like
            The env's observation.

        Returns
        -------
        numpy.ndarray
            float32, the estimates' observation then ``wheel_acceleration_rms`` [m/s^2].
        """
        x = super().augment(obs)
        a = float(obs[self._wheel])
        self._count += 1
        self._mean_sq += self._beta * (a * a - self._mean_sq)
        rms = math.sqrt(self._mean_sq / (1.0 - (1.0 - self._beta) ** self._count))
        return np.append(x, np.float32(min(rms, self._bound)))


class SkyhookResidual(RoughnessObservation):
    """A residual policy on the tuned skyhook: the policy's action is *added* to the
    action of the project's tuned continuous skyhook in ``sensors`` mode.

    Residual policy learning (Johannink et al., "Residual reinforcement learning for
    robot control", ICRA 2019; Silver et al., "Residual policy learning", arXiv
    1812.06298, 2018) starts the agent from a good classical controller instead of from
    noise: a residual of zero *is* the tuned skyhook, and the agent learns only what the
    law misses (on this testbed: how to trade comfort for tyre load on rougher roads,
    which skyhook ignores).  The prior is the law every comparison table calls
    ``skyhook[sensors]`` (:class:`controllers.laws.SkyhookContinuous` with the gain of
    ``controllers/data/tuned_gains.json``, its Kalman filter on the production sensors),
    run at the agent's decisions on the agent's observation; nothing it reads is
    privileged.

    The observation is :class:`RoughnessObservation`'s with the prior's action appended
    (``skyhook_action``, in the env's action units), so the policy knows what it
    corrects.  :meth:`step` applies ``clip(prior + residual)`` to the env's action box
    (the only clipping; the env's own action mapping follows), and :meth:`combine` does
    the same for a bundle played in the harness
    (:class:`controllers.agent.AgentController`).

    Parameters
    ----------
    env : gymnasium.Env
        As for :class:`EstimatorObservation` (skyhook reads the body velocity estimate
        and the deflection-rate sensor, ``deflection_rate_estimate``).

    Attributes
    ----------
    prior : controllers.laws.SkyhookContinuous
        The tuned skyhook in ``sensors`` mode, bound to the env.
    prior_action : numpy.ndarray
        The prior's action at the latest observation (float32, the action space's
        shape).
    """

    ADDS = ("Kalman velocity estimates + wheel acceleration RMS + tuned skyhook's action "
            "(residual policy)")

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        from controllers.laws import SkyhookContinuous
        from controllers.tune.results import load_tuned_gains

        u = env.unwrapped
        gains = load_tuned_gains().get("skyhook", {})
        self.prior = SkyhookContinuous(mode="sensors", **gains).bind(u)
        space = env.action_space
        self._low = np.asarray(space.low, np.float32)
        self._high = np.asarray(space.high, np.float32)
        self.prior_action = np.zeros(space.shape, np.float32)
        self.observation_names = self.observation_names + ("skyhook_action",)
        base = self.observation_space
        self.observation_space = spaces.Box(np.append(base.low, self._low.min()),
                                            np.append(base.high, self._high.max()),
                                            dtype=np.float32)

    def start(self, obs) -> np.ndarray:
        """Reset the filters and the prior at an episode's first observation.

        Parameters
        ----------
        obs : array_like
            The env's reset observation.

        Returns
        -------
        numpy.ndarray
            As :meth:`augment`.
        """
        self.prior.reset(obs=obs)
        return super().start(obs)

    def augment(self, obs) -> np.ndarray:
        """:meth:`RoughnessObservation.augment`, then the prior's action at ``obs``.

        Parameters
        ----------
        obs : array_like
            The env's observation.

        Returns
        -------
        numpy.ndarray
            float32, the roughness observation then ``skyhook_action``.
        """
        x = super().augment(obs)
        self.prior_action = np.asarray(self.prior.action(obs), np.float32).reshape(
            self._low.shape)
        return np.append(x, self.prior_action.reshape(-1)[0])

    def combine(self, residual) -> np.ndarray:
        """The action the env receives: ``clip(prior_action + residual)`` to the box.

        Parameters
        ----------
        residual : array_like
            The policy's action (the action space's shape).

        Returns
        -------
        numpy.ndarray
            float32, inside the env's action box.
        """
        r = np.asarray(residual, np.float32).reshape(self._low.shape)
        return np.clip(self.prior_action + r, self._low, self._high)

    def step(self, action):
        return super().step(self.combine(action))


#: The wrappers ``ces-train`` accepts as ``env_wrapper``, by dotted class name.
WRAPPER_CLASSES: dict[str, type[EstimatorObservation]] = {
    f"{__name__}.{c.__name__}": c
    for c in (EstimatorObservation, RoughnessObservation, SkyhookResidual)}
#: Their names (what ``env_wrapper`` may say).
OBSERVATION_WRAPPERS = tuple(WRAPPER_CLASSES)
