"""The search space of the gain tuning: :class:`Variable` and the tunable laws, :data:`LAWS`.

A :class:`LawSpec` says how to tune one law of :data:`controllers.registry.LAWS` (its
class comes from there): its search box (:class:`Variable`, log scale for the gains that
span a decade or more), the gains it derives by itself, how search variables become
constructor keywords, and which keywords a gains file may set.  The boxes are those of
the :mod:`controllers.tune` docstring table.  Imports the law modules and the registry.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ces_env.common.validation import check_range, lookup
from controllers.base import Controller
from controllers.laws import body_critical_damping, sh_add_crossover, wheel_critical_damping
from controllers.registry import law

#: Laws the command line tunes by default (``passive`` is there to check the search).
TUNED_LAWS = ("skyhook", "groundhook", "hybrid", "add", "sh_add", "lqr")

#: The allowed range of each gain a gains file may set, ``(lower, upper, lower_open)``:
#: the damping gains and the crossover above 0, the blend in [0, 1], the currents and the
#: LQR weights at least 0 (a law checks its currents against the valve's range when it is
#: bound to an env).
GAIN_RANGES: dict[str, tuple[float, float, bool]] = {
    "c_sky_n_s_per_m": (0.0, math.inf, True), "c_gnd_n_s_per_m": (0.0, math.inf, True),
    "crossover_rad_s": (0.0, math.inf, True), "alpha": (0.0, 1.0, False),
    "current_a": (0.0, math.inf, False), "low_current_a": (0.0, math.inf, False),
    "high_current_a": (0.0, math.inf, False), "comfort_weight": (0.0, math.inf, False),
    "road_holding_weight": (0.0, math.inf, False), "travel_weight": (0.0, math.inf, False),
    "force_weight": (0.0, math.inf, False),
}


@dataclass(frozen=True)
class Variable:
    """One search variable and its box.

    Attributes
    ----------
    name : str
        Name (a constructor keyword of the law, or a variable its keywords derive from).
    lower, upper : float
        Bounds, in the variable's unit.
    unit : str
        Unit, for the tables.
    log : bool
        Search ``log(x)`` uniformly (for gains spanning a decade or more).
    """

    name: str
    lower: float
    upper: float
    unit: str = ""
    log: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)
                and self.lower < self.upper):
            raise ValueError(f"Variable {self.name!r}: need finite lower < upper, got "
                             f"[{self.lower}, {self.upper}]")
        if self.log and self.lower <= 0.0:
            raise ValueError(f"Variable {self.name!r}: a log-scale variable needs lower > 0,"
                             f" got {self.lower}")

    def from_unit(self, u: float) -> float:
        """The value at ``u`` in [0, 1] (clipped) of the unit interval.

        Parameters
        ----------
        u : float
            Position in the box, 0 at :attr:`lower`, 1 at :attr:`upper` (linear in
            ``log(x)`` when :attr:`log`).

        Returns
        -------
        float
            The variable's value, in its unit.
        """
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return float(math.exp(math.log(self.lower)
                                  + u * (math.log(self.upper) - math.log(self.lower))))
        return float(self.lower + u * (self.upper - self.lower))

    def to_unit(self, x: float) -> float:
        """Inverse of :meth:`from_unit` (clipped to [0, 1]).

        Parameters
        ----------
        x : float
            The variable's value, in its unit (> 0 when :attr:`log`).

        Returns
        -------
        float
            Its position in the box, in [0, 1].
        """
        if self.log:
            u = (math.log(x) - math.log(self.lower)) / (math.log(self.upper)
                                                         - math.log(self.lower))
        else:
            u = (x - self.lower) / (self.upper - self.lower)
        return min(max(float(u), 0.0), 1.0)


def _identity_kwargs(values: Mapping[str, float], env) -> dict[str, float]:
    """The default :attr:`LawSpec.to_kwargs`: each search variable is a keyword.

    Parameters
    ----------
    values : mapping of str to float
        Search variable name -> value.
    env : gymnasium.Env
        The (unwrapped) env; unused.

    Returns
    -------
    dict of str to float
    """
    return {k: float(v) for k, v in values.items()}


@dataclass(frozen=True)
class LawSpec:
    """How to tune one law.

    Attributes
    ----------
    name : str
        The law's name in :data:`LAWS`, the command line and the gains file.
    cls : type
        The law class.
    variables : callable
        ``variables(env) -> tuple[Variable, ...]``: the search box for the (unwrapped)
        env the law will run on.
    defaults : callable
        ``defaults(env) -> dict``: the constructor keywords the law derives by itself.
    to_kwargs : callable
        ``to_kwargs(values, env) -> dict``: search variables to constructor keywords
        (default: the same names).
    keywords : tuple of str
        Constructor keywords a gains file may set for this law.
    """

    name: str
    cls: type[Controller]
    variables: Callable[[Any], tuple[Variable, ...]]
    defaults: Callable[[Any], dict[str, float]]
    keywords: tuple[str, ...]
    to_kwargs: Callable[[Mapping[str, float], Any], dict[str, float]] = _identity_kwargs

    def check_gains(self, gains: Mapping[str, Any]) -> dict[str, float]:
        """``gains`` as floats, each a real number in its range (:data:`GAIN_RANGES`).

        Parameters
        ----------
        gains : mapping of str to float
            Constructor keyword -> value (a subset of :attr:`keywords`).

        Returns
        -------
        dict of str to float

        Raises
        ------
        ValueError
            A keyword not in :attr:`keywords`.
        ValidationTypeError
            A value that is not a real number (a str, a bool, None, ...), naming
            ``<law>.<keyword>``.
        ValidationError
            A NaN, infinite or out-of-range value, naming ``<law>.<keyword>`` and the
            allowed range.
        """
        unknown = sorted(set(gains) - set(self.keywords))
        if unknown:
            raise ValueError(f"law {self.name!r} has no gain(s) {unknown}; its gains are "
                             f"{list(self.keywords)}")
        out = {}
        for k, v in gains.items():
            lo, hi, lo_open = GAIN_RANGES.get(k, (-math.inf, math.inf, False))
            out[k] = check_range(f"{self.name}.{k}", v, lo, hi, lo_open=lo_open,
                                 hi_open=math.isinf(hi))
        return out

    def make(self, mode: str = "oracle", name: str | None = None,
             **gains: float) -> Controller:
        """A law instance with ``gains`` (constructor keywords; others keep defaults).

        Parameters
        ----------
        mode : {"oracle", "sensors"}
            Where the law's measurements come from.
        name : str, optional
            Label in the tables; default the class's.
        **gains : float
            Constructor keywords of :attr:`keywords`.

        Returns
        -------
        Controller
            Fresh, unbound.

        Raises
        ------
        ValueError
            A keyword not in :attr:`keywords` (:meth:`check_gains`).
        """
        kw = self.check_gains(gains)
        return self.cls(**kw, mode=mode, name=name)


def _span(env) -> tuple[float, float]:
    lo, hi = (float(x) for x in env.current_range_a)
    return lo, hi


def _hybrid_kwargs(values: Mapping[str, float], env) -> dict[str, float]:
    car = env.config.car_params
    s = float(values["gain_scale"])
    return {"alpha": float(values["alpha"]),
            "c_sky_n_s_per_m": s * body_critical_damping(car),
            "c_gnd_n_s_per_m": s * wheel_critical_damping(car)}


def _lqr_kwargs(values: Mapping[str, float], env) -> dict[str, float]:
    return {"comfort_weight": 1.0, **_identity_kwargs(values, env)}


def _hard_current(env) -> Variable:
    lo, hi = _span(env)
    return Variable("high_current_a", lo + 0.05 * (hi - lo), hi, "A")


def _one_gain_law(name: str, key: str, critical: Callable) -> LawSpec:
    """A law with one damping gain [N s/m], searched on 0.1-4 x ``critical(car)``, log."""
    return LawSpec(
        name, law(name).cls,
        lambda env: (Variable(key, 0.1 * critical(env.config.car_params),
                              4.0 * critical(env.config.car_params), "N s/m", log=True),),
        lambda env: {key: critical(env.config.car_params)},
        (key,))


#: The tunable laws (the :mod:`controllers.tune` docstring table), by their names in
#: :data:`controllers.registry.LAWS`.
LAWS: dict[str, LawSpec] = {s.name: s for s in (
    _one_gain_law("skyhook", "c_sky_n_s_per_m", body_critical_damping),
    _one_gain_law("groundhook", "c_gnd_n_s_per_m", wheel_critical_damping),
    LawSpec("hybrid", law("hybrid").cls,
            lambda env: (Variable("alpha", 0.0, 1.0), Variable("gain_scale", 0.1, 4.0,
                                                               log=True)),
            lambda env: _hybrid_kwargs({"alpha": 0.5, "gain_scale": 1.0}, env),
            ("alpha", "c_sky_n_s_per_m", "c_gnd_n_s_per_m"), _hybrid_kwargs),
    LawSpec("add", law("add").cls, lambda env: (_hard_current(env),),
            lambda env: {"high_current_a": _span(env)[1]},
            ("low_current_a", "high_current_a")),
    LawSpec("sh_add", law("sh_add").cls,
            lambda env: (Variable("crossover_rad_s",
                                  0.05 * sh_add_crossover(env.config.car_params),
                                  4.0 * sh_add_crossover(env.config.car_params),
                                  "rad/s", log=True), _hard_current(env)),
            lambda env: {"crossover_rad_s": sh_add_crossover(env.config.car_params),
                         "high_current_a": _span(env)[1]},
            ("crossover_rad_s", "low_current_a", "high_current_a")),
    LawSpec("lqr", law("lqr").cls,
            lambda env: (Variable("road_holding_weight", 1e-3, 1e2, log=True),
                         Variable("travel_weight", 1e-3, 1e1, log=True)),
            lambda env: {"comfort_weight": env.config.reward.comfort_weight,
                         "road_holding_weight": env.config.reward.road_holding_weight,
                         "travel_weight": env.config.reward.travel_weight},
            ("comfort_weight", "road_holding_weight", "travel_weight", "force_weight"),
            _lqr_kwargs),
    LawSpec("passive", law("passive").cls,
            lambda env: (Variable("current_a", *_span(env), "A"),),
            lambda env: {"current_a": _span(env)[0]}, ("current_a",)),
)}


def law_spec(name: str) -> LawSpec:
    """The :class:`LawSpec` of ``name``; ValueError listing the tunable laws otherwise.

    Parameters
    ----------
    name : str
        A key of :data:`LAWS`.

    Returns
    -------
    LawSpec

    Raises
    ------
    ValueError
        Not a key of :data:`LAWS`.
    """
    return lookup("law", name, LAWS)
