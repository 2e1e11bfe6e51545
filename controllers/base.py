"""The controller interface shared by every law, and the adapter for trained policies.

A :class:`Controller` declares the measurements it needs (:attr:`Controller.needs`, names
of :data:`MEASUREMENTS`), is bound to an environment (:meth:`Controller.bind`: car,
valve, control period, current range and the derived default parameters), reset with a
seed, and maps measurements to a solenoid current command [A]::

    ctrl = Skyhook(mode="sensors").bind(env)
    obs, info = env.reset(seed=0)
    ctrl.reset(seed=0, obs=obs, info=info)
    while True:
        action = ctrl.action(obs, info)          # in the env's action space
        obs, r, term, trunc, info = env.step(action)

Two modes:

``oracle``
    The measurements are the true states from ``info`` (to study the law itself).
``sensors``
    Only the observation: a measurement the observation holds is read from it (e.g.
    ``body_acceleration``), the others come from the Kalman filter of
    :mod:`controllers.estimator`, fed by the body and wheel accelerometers and the
    deflection sensor (what a production car can really do).

A trained policy (anything with ``predict(obs, deterministic=True) -> (action, state)``,
e.g. a stable-baselines3 model) is wrapped by :class:`PolicyController` and then runs
through the same harness; its actions go through the environment's action mapping in the
mode its action space says (Box(-1, 1): normalised), or it is refused.  Nothing here
imports torch or stable-baselines3.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

from ces_env.common.validation import choice
from ces_env.env.single import action_to_current
from ces_env.physics.valve import Solenoid
from controllers.estimator import ESTIMATOR_SENSORS, QuarterCarKalmanFilter

#: Measurements a law can ask for: name -> (unit, where ``oracle`` mode reads it).
MEASUREMENTS: dict[str, tuple[str, str]] = {
    "body_velocity": ("m/s", "body_velocity_m_s"),
    "wheel_velocity": ("m/s", "wheel_velocity_m_s"),
    "deflection_rate": ("m/s", "deflection_rate_m_s"),
    "deflection": ("m", "deflection_m"),
    "body_acceleration": ("m/s^2", "body_acceleration_m_s2"),
    "wheel_acceleration": ("m/s^2", "wheel_acceleration_m_s2"),
    "tyre_deflection": ("m", "wheel_position_m - road_height_m"),
}

#: Sensor names of the observation that measure a :data:`MEASUREMENTS` entry directly.
_DIRECT_SENSORS = {
    "body_velocity": "body_velocity", "wheel_velocity": "wheel_velocity",
    "deflection_rate": "deflection_rate", "deflection": "deflection",
    "body_acceleration": "body_acceleration", "wheel_acceleration": "wheel_acceleration",
}
MODES = ("oracle", "sensors")


class Controller(ABC):
    """Base class of the semi-active laws.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        Where measurements come from (module docstring).
    name : str, optional
        Label in the harness tables; default the class's :attr:`label`.

    Attributes
    ----------
    needs : tuple of str
        Measurements the law reads (keys of :data:`MEASUREMENTS`).
    """

    needs: tuple[str, ...] = ()
    label: str = "controller"

    def __init__(self, mode: str = "oracle", name: str | None = None) -> None:
        choice("mode", mode, MODES)
        for n in self.needs:
            if n not in MEASUREMENTS:
                raise ValueError(f"{type(self).__name__}.needs has unknown {n!r}")
        self.mode = mode
        self.name = name or (self.label if mode == "oracle" else f"{self.label}[sensors]")
        self._env = None
        self.estimator = None
        sol = Solenoid()  # replaced by the bound env's range in bind()
        self.current_range_a: tuple[float, float] = (sol.current_min_a, sol.current_max_a)
        self._obs_index: dict[str, int] = {}
        self.rng = np.random.default_rng()

    # -- binding ----------------------------------------------------------------------
    def bind(self, env) -> Controller:
        """Attach to an environment: read its parameters, derive defaults, build the
        estimator in ``sensors`` mode.  Returns ``self``.

        Parameters
        ----------
        env : gymnasium.Env
            A ``ces_env`` environment, wrapped or not.
        """
        u = env.unwrapped
        self._env = u
        self.current_range_a = tuple(float(x) for x in u.current_range_a)
        self.dt_s = float(u.dt)
        self.car = u.config.car_params
        self._obs_index = {n: k for k, n in enumerate(u.observation_names)}
        self.estimator = None
        if self.mode == "sensors":
            missing = [n for n in self.needs if _DIRECT_SENSORS.get(n) not in self._obs_index]
            if missing:
                lack = [s for s in ESTIMATOR_SENSORS if s not in self._obs_index]
                if lack:
                    raise ValueError(
                        f"{self.name} needs {missing} in sensors mode: the estimator needs "
                        f"the sensors {lack}, which the observation "
                        f"{u.observation_names} lacks")
                self.estimator = QuarterCarKalmanFilter.from_env(u)
        self._setup(u)
        return self

    def _setup(self, env) -> None:  # noqa: B027 - optional hook
        """Derive law parameters from the bound env (subclasses)."""

    def _require_bound(self) -> None:
        if self._env is None:
            raise RuntimeError(f"{self.name}: call bind(env) before use")

    # -- episode ----------------------------------------------------------------------
    def reset(self, seed: int | None = None, obs=None, info: Mapping[str, Any] | None = None
              ) -> None:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            Seeds :attr:`rng` (for randomised laws; the classical ones are deterministic).
        obs, info : optional
            The env's reset output; the estimator starts from the measured deflection.
        """
        self._require_bound()
        self.rng = np.random.default_rng(seed)
        if self.estimator is not None:
            d = 0.0
            if obs is not None and "deflection" in self._obs_index:
                d = float(obs[self._obs_index["deflection"]])
            self.estimator.reset(d)
        self._reset_law()

    def _reset_law(self) -> None:  # noqa: B027 - optional hook
        """Reset any internal state of the law (subclasses)."""

    # -- measurement and command --------------------------------------------------------
    def measure(self, obs, info: Mapping[str, Any] | None) -> dict[str, float]:
        """The measurements of :attr:`needs`, from ``info`` or the observation.

        Call once per control period (in ``sensors`` mode it advances the estimator).

        Parameters
        ----------
        obs : array_like
            The env's observation (read in ``sensors`` mode, by position in
            ``env.observation_names``).
        info : mapping or None
            The env's info dict (the true states; required in ``oracle`` mode).

        Returns
        -------
        dict of str to float
            Measurement name -> value, in the units of :data:`MEASUREMENTS`.

        Raises
        ------
        ValueError
            ``oracle`` mode without ``info``.
        """
        if self.mode == "oracle":
            if info is None:
                raise ValueError(f"{self.name} is in oracle mode and needs info")
            return {n: _from_info(n, info) for n in self.needs}
        idx = self._obs_index
        est = None
        if self.estimator is not None:
            est = self.estimator.update(float(obs[idx["body_acceleration"]]),
                                        float(obs[idx["wheel_acceleration"]]),
                                        float(obs[idx["deflection"]]))
        out = {}
        for n in self.needs:
            s = _DIRECT_SENSORS.get(n)
            if s in idx:
                out[n] = float(obs[idx[s]])
            else:
                out[n] = est[n]
        return out

    @abstractmethod
    def command(self, m: Mapping[str, float]) -> float:
        """The law: measurements to a current command [A] (before clipping).

        Parameters
        ----------
        m : mapping of str to float
            The measurements of :attr:`needs` (from :meth:`measure`).

        Returns
        -------
        float
            The current command [A]; :meth:`__call__` clips it to :attr:`current_range_a`.
        """

    def __call__(self, obs, info: Mapping[str, Any] | None = None) -> float:
        """Current command [A] for this period, inside :attr:`current_range_a`."""
        self._require_bound()
        i = float(self.command(self.measure(obs, info)))
        if not np.isfinite(i):
            raise ValueError(f"{self.name} produced a non-finite current {i!r}")
        lo, hi = self.current_range_a
        return min(max(i, lo), hi)

    def action(self, obs, info: Mapping[str, Any] | None = None) -> np.ndarray:
        """The command as an action of the bound env's action space (float32, (1,)).

        Parameters
        ----------
        obs : array_like
            The env's observation.
        info : mapping, optional
            The env's info dict (required in ``oracle`` mode).

        Returns
        -------
        numpy.ndarray
            Shape (1,), float32, as :func:`current_to_action` gives it.
        """
        return current_to_action(self._env, self(obs, info))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, mode={self.mode!r})"


def _from_info(name: str, info: Mapping[str, Any]) -> float:
    if name == "tyre_deflection":
        return float(info["wheel_position_m"]) - float(info["road_height_m"])
    return float(info[MEASUREMENTS[name][1]])


def current_to_action(env, current_a: float) -> np.ndarray:
    """A current [A] as an action of ``env``'s action space (inverse of
    ``env.action_to_current``).

    Parameters
    ----------
    env : gymnasium.Env
        A ``ces_env`` environment, wrapped or not (its action mode and current range
        are read).
    current_a : float
        The current [A]; clipped to the env's current range.

    Returns
    -------
    numpy.ndarray
        Shape (1,), float32: in [-1, 1] in ``normalised`` mode, else the current [A].
    """
    u = env.unwrapped
    lo, hi = u.current_range_a
    if u.config.action_mode == "normalised":
        a = 2.0 * (current_a - lo) / (hi - lo) - 1.0
        return np.array([min(max(a, -1.0), 1.0)], np.float32)
    return np.array([min(max(current_a, lo), hi)], np.float32)


#: Action modes a policy's actions can be in (those of :class:`ces_env.env.config.EnvConfig`).
POLICY_ACTION_MODES = ("normalised", "amperes")


def _space_bounds(space: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """``(low, high)`` of a Box-like action space, or None when it has none."""
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if low is None or high is None:
        return None
    return np.asarray(low, float).reshape(-1), np.asarray(high, float).reshape(-1)


def infer_action_mode(space: Any, current_range_a: tuple[float, float] | None = None) -> str:
    """The action mode of a policy's action space, or ValueError saying why none fits.

    Parameters
    ----------
    space : gymnasium.spaces.Box or None
        The policy's action space (``model.action_space`` of stable-baselines3).
    current_range_a : (float, float), optional
        The environment's current range [A]; needed to recognise an ``amperes`` space.

    Returns
    -------
    str
        ``"normalised"`` for Box(-1, 1, (1,)) (the registered environment's default);
        ``"amperes"`` for Box(i_min, i_max, (1,)) equal to ``current_range_a``.

    Raises
    ------
    ValueError
        No action space, a shape other than (1,), or bounds that are neither.
    """
    bounds = _space_bounds(space)
    if bounds is None:
        raise ValueError(
            f"the policy's action space {space!r} is not a Box: its actions cannot be "
            "mapped to a current; pass action_mode='normalised' (Box(-1, 1), the registered "
            "environment's default) or 'amperes' (the current in A)")
    low, high = bounds
    if low.size != 1 or high.size != 1:
        raise ValueError(f"the policy's action space has shape {low.shape}, not (1,): it "
                         "is not a CES current command")
    if np.allclose([low[0], high[0]], [-1.0, 1.0], rtol=0.0, atol=1e-6):
        return "normalised"
    if current_range_a is not None and np.allclose(
            [low[0], high[0]], current_range_a, rtol=1e-6, atol=1e-6):
        return "amperes"
    rng = ("" if current_range_a is None else
           f" or the environment's current range Box({current_range_a[0]:g}, "
           f"{current_range_a[1]:g}) [A]")
    raise ValueError(
        f"the policy's action space Box({low[0]:g}, {high[0]:g}) is neither the "
        f"normalised Box(-1, 1){rng}: refusing to guess what its actions mean; pass "
        f"action_mode= one of {POLICY_ACTION_MODES} if you know")


class PolicyController:
    """Adapter: a trained policy behaves like a :class:`Controller` in the harness.

    Every action goes through the environment's own action mapping
    (:func:`ces_env.env.single.action_to_current`) in the *policy's* action mode, then is
    re-expressed in the bound environment's action space (the harness runs its
    environments in amperes): a policy trained on the registered Box(-1, 1) environment
    gets ``+1 -> i_max``, ``0 -> (i_min + i_max) / 2``, ``-1 -> i_min`` here as there.

    Parameters
    ----------
    policy : object
        Anything with ``predict(obs, deterministic=True) -> (action, state)`` (a
        stable-baselines3 model, or a plain object).
    name : str, optional
        Label in the harness tables; default the policy's class name.
    deterministic : bool
        Passed to ``predict``.
    action_mode : {"normalised", "amperes"}, optional
        What the policy's actions are.  Default: read from ``policy.action_space``
        (:func:`infer_action_mode`); a policy without one, or whose space is neither
        Box(-1, 1) nor the environment's current range, is refused with ValueError (at
        construction, or at :meth:`bind` for an ampere range).
    control_period_s : float, optional
        The policy's decision period [s] (the control period it was trained at).  The
        environment's control period must divide it; the policy then decides every
        ``control_period_s / env.dt`` steps and its current is held in between.  None:
        it decides every step of the bound environment.

    Notes
    -----
    Recurrent policies get their ``state`` back on the next call and
    ``episode_start`` when the policy's ``predict`` accepts it.
    """

    mode = "sensors"
    needs: tuple[str, ...] = ()

    def __init__(self, policy: Any, name: str | None = None, deterministic: bool = True,
                 action_mode: str | None = None, control_period_s: float | None = None
                 ) -> None:
        if not callable(getattr(policy, "predict", None)):
            raise TypeError(f"{policy!r} has no predict(obs, deterministic=...) method")
        if action_mode is not None:
            choice("action_mode", action_mode, POLICY_ACTION_MODES)
        self.policy = policy
        self.name = name or type(policy).__name__
        self.deterministic = deterministic
        self._explicit_mode = action_mode
        self.action_mode: str | None = action_mode
        if action_mode is None:
            try:
                self.action_mode = infer_action_mode(getattr(policy, "action_space", None))
            except ValueError:
                if _space_bounds(getattr(policy, "action_space", None)) is None:
                    raise
                self.action_mode = None  # maybe an ampere range: decided at bind()
        if control_period_s is not None and not control_period_s > 0:
            raise ValueError(f"control_period_s = {control_period_s!r} must be > 0 [s]")
        self.control_period_s = control_period_s
        self.hold_steps = 1
        self._env = None
        self._state = None
        self._start = True
        self._k = 0
        self._current_a = math.nan

    @property
    def normalised(self) -> bool:
        """True when the policy's actions are in the normalised Box(-1, 1)."""
        return self.action_mode == "normalised"

    def bind(self, env) -> PolicyController:
        """Attach to an environment (returns ``self``).

        Parameters
        ----------
        env : gymnasium.Env
            A ``ces_env`` environment, wrapped or not.

        Returns
        -------
        PolicyController
            ``self``.

        Raises
        ------
        ValueError
            The policy's action space does not fit the environment's current range, or
            the environment's control period does not divide the policy's.
        """
        u = env.unwrapped
        self._env = u
        self.current_range_a = tuple(float(x) for x in u.current_range_a)
        if self._explicit_mode is None:
            self.action_mode = infer_action_mode(getattr(self.policy, "action_space", None),
                                                 self.current_range_a)
        self.hold_steps = decision_hold_steps(self.control_period_s, float(u.dt), self.name)
        return self

    def reset(self, seed: int | None = None, obs=None, info=None) -> None:
        """Start an episode (clears a recurrent state and the held action).

        Parameters
        ----------
        seed : int, optional
            Unused (the policy's own randomness is not reseeded here).
        obs, info : optional
            The env's reset output; unused.
        """
        self._state = None
        self._start = True
        self._k = 0
        self._current_a = math.nan

    def _policy_input(self, obs) -> Any:
        """What the policy is given at a decision (subclasses: normalisation, stacking)."""
        return obs

    def policy_action(self, obs) -> np.ndarray:
        """The policy's raw action for ``obs`` (in the policy's own action space).

        ``predict`` gets the previous ``state`` and ``episode_start`` when it accepts
        them, else only ``deterministic``.

        Parameters
        ----------
        obs : array_like
            The environment's observation at the decision.

        Returns
        -------
        numpy.ndarray
            The flat ``float32`` action.
        """
        x = self._policy_input(obs)
        try:
            act, state = self.policy.predict(x, state=self._state,
                                             episode_start=np.array([self._start]),
                                             deterministic=self.deterministic)
        except TypeError:
            act, state = self.policy.predict(x, deterministic=self.deterministic)
        self._state = state
        self._start = False
        return np.asarray(act, np.float32).reshape(-1)

    def __call__(self, obs, info=None) -> float:
        """The current [A] for this control period: the policy's action, mapped by its
        action mode; held between the policy's decisions."""
        if self._env is None:
            raise RuntimeError(f"{self.name}: call bind(env) before use")
        if self._k % self.hold_steps == 0:
            self._current_a = float(action_to_current(self.policy_action(obs),
                                                      self.action_mode,
                                                      self.current_range_a))
        self._k += 1
        return self._current_a

    def action(self, obs, info=None) -> np.ndarray:
        """The command as an action of the bound env's action space (float32, (1,)).

        Parameters
        ----------
        obs : array_like
            The env's observation.
        info : mapping, optional
            Unused (a policy sees only the observation).

        Returns
        -------
        numpy.ndarray
            Shape (1,), float32, as :func:`current_to_action` gives it.
        """
        return current_to_action(self._env, self(obs, info))

    def __repr__(self) -> str:
        return f"PolicyController(name={self.name!r}, action_mode={self.action_mode!r})"


def decision_hold_steps(policy_period_s: float | None, env_dt_s: float, name: str = "policy"
                        ) -> int:
    """Environment steps per decision of a policy with period ``policy_period_s`` [s].

    Parameters
    ----------
    policy_period_s : float or None
        The policy's decision period [s]; None: it decides every step.
    env_dt_s : float
        The environment's control period [s].
    name : str
        The policy's name, for the error message.

    Returns
    -------
    int
        ``policy_period_s / env_dt_s`` rounded (>= 1); 1 when ``policy_period_s`` is None.

    Raises
    ------
    ValueError
        The environment's control period is longer than the policy's, or does not
        divide it (to 1e-6 relative).
    """
    if policy_period_s is None:
        return 1
    ratio = policy_period_s / env_dt_s
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > 1e-6 * ratio:
        raise ValueError(
            f"{name} decides every {policy_period_s * 1e3:g} ms; the environment's control "
            f"period {env_dt_s * 1e3:g} ms must divide it (run the scenario at "
            f"{policy_period_s * 1e3:g} ms or an integer fraction of it)")
    return m


def as_controller(obj: Any) -> Controller | PolicyController:
    """A :class:`Controller` as is; anything with ``predict`` wrapped in
    :class:`PolicyController`.

    Parameters
    ----------
    obj : object
        A :class:`Controller`, a :class:`PolicyController`, or a policy with ``predict``.

    Returns
    -------
    Controller or PolicyController

    Raises
    ------
    TypeError
        Neither a controller nor a policy with ``predict``.
    """
    if isinstance(obj, Controller | PolicyController):
        return obj
    if callable(getattr(obj, "predict", None)):
        return PolicyController(obj)
    raise TypeError(f"{obj!r} is neither a Controller nor a policy with predict()")
