"""The classical semi-active laws of docs/model.md §7 on the real CES valve.

Notation: body velocity ``z_s'``, wheel velocity ``z_u'``, deflection rate
``v = z_s' - z_u'`` (positive in extension), body acceleration ``z_s''``.  A damper force
is positive when it resists extension, so a force is realisable only when ``F v > 0``.

On-off laws choose between the softest and hardest currents (``c_min`` and ``c_max`` of
docs/model.md §7 *are* ``i_min`` and ``i_max`` on this valve).  Continuous laws compute a
desired force and go through the inverse valve map (:class:`ForceLaw`,
:mod:`controllers.inverse_map`), which clips the request to what the valve can give at
the current deflection rate: the reachable band ``[F(v, i_min), F(v, i_max)]`` replaces
the viscous bounds ``[c_min v, c_max v]``, which on a pressure-control valve are far from
the real limits (at 2 cm/s the softest setting gives ~26 N, not ``c_min v`` ~ 8 N, and
the hardest ~365 N, not ``c_max v`` ~ 129 N).

Default parameters, all derived from the car and valve the law is bound to:

==================  ===========================================  ==========================
parameter           default                                      reason
==================  ===========================================  ==========================
``c_sky``           ``2 sqrt(k_s m_s)`` (5.7 kN s/m benchmark)   critical damping of the
                                                                 body on an inertial
                                                                 reference [std: Karnopp]
``c_gnd``           ``2 sqrt((k_s + k_t) m_u)`` (7.3 kN s/m)     critical damping of the
                                                                 wheel-hop mode [std]
``alpha``           0.5                                          equal blend [std:
                                                                 Ahmadian's hybrid]
``crossover``       ``sqrt(w_body w_hop)`` (22.4 rad/s)          geometric mean of the body
                                                                 and wheel-hop modes, where
                                                                 the SH and ADD responses
                                                                 cross [est]
``low_current_a``   ``i_min`` (on-off laws)                      docs/model.md §7 [std]
``high_current_a``  ``i_max`` (on-off laws)                      docs/model.md §7 [std]
``c_min, c_max``    ends of ``ReducedValve.damping_n_s_per_m``   LS viscous fit of the map
                                                                 over +-0.5 m/s (0.42 and
                                                                 6.4 kN s/m): reported, and
                                                                 used by the LQR clip
==================  ===========================================  ==========================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from controllers.base import Controller
from controllers.inverse_map import InverseValveMap


def body_critical_damping(car) -> float:
    """``2 sqrt(k_s m_s)`` [N s/m]: critical damping of the body on the sky.

    Parameters
    ----------
    car : ces_env.physics.car.QuarterCarParams
        The car.
    """
    return 2.0 * math.sqrt(car.spring_rate_n_per_m * car.sprung_mass_kg)


def wheel_critical_damping(car) -> float:
    """``2 sqrt((k_s + k_t) m_u)`` [N s/m]: critical damping of the wheel-hop mode.

    Parameters
    ----------
    car : ces_env.physics.car.QuarterCarParams
        The car.
    """
    return 2.0 * math.sqrt((car.spring_rate_n_per_m + car.tyre_rate_n_per_m)
                           * car.unsprung_mass_kg)


def sh_add_crossover(car) -> float:
    """``sqrt(w_body w_hop)`` [rad/s], the default SH-ADD crossover (module docstring).

    Parameters
    ----------
    car : ces_env.physics.car.QuarterCarParams
        The car.
    """
    return 2.0 * math.pi * math.sqrt(car.body_frequency_hz * car.wheel_hop_frequency_hz)


def _gain(given: float | None, default: Callable[[object], float], car) -> float:
    """A law's gain: ``given`` as a float, or ``default(car)`` when None."""
    return default(car) if given is None else float(given)


def _skyhook_force(c_sky_n_s_per_m: float, vs: float, v: float) -> float:
    """Skyhook force [N]: ``c_sky z_s'`` when ``z_s' v > 0`` (dissipative), else 0."""
    return c_sky_n_s_per_m * vs if vs * v > 0.0 else 0.0


def _groundhook_force(c_gnd_n_s_per_m: float, vu: float, v: float) -> float:
    """Groundhook force [N]: ``-c_gnd z_u'`` when ``-z_u' v > 0`` (dissipative), else 0."""
    return -c_gnd_n_s_per_m * vu if -vu * v > 0.0 else 0.0


# ---------------------------------------------------------------------------------------
# Passive
# ---------------------------------------------------------------------------------------
class PassiveConstant(Controller):
    """Constant current: the passive baselines.

    Parameters
    ----------
    current_a : float or {"softest", "hardest"}
        The current [A]; ``"softest"``/``"hardest"`` are the env's range ends.
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    """

    label = "passive"

    def __init__(self, current_a: float | str = "softest", mode: str = "oracle",
                 name: str | None = None) -> None:
        if isinstance(current_a, str):
            if current_a not in ("softest", "hardest"):
                raise ValueError(f"current_a = {current_a!r}: a float, 'softest' or 'hardest'")
            label = f"passive_{current_a}"
        else:
            if not math.isfinite(float(current_a)):
                raise ValueError(f"current_a = {current_a!r} must be finite")
            label = f"passive_{float(current_a):.2f}A"
        self.label = label
        self.current_a = current_a
        super().__init__(mode, name)
        self.estimator = None

    def bind(self, env) -> PassiveConstant:
        """Attach to an env (a passive law needs no estimator).

        Parameters
        ----------
        env : gymnasium.Env
            A :class:`~ces_env.env.single.SemiActiveQuarterCarEnv`, possibly wrapped.

        Returns
        -------
        PassiveConstant
            ``self``.
        """
        mode, self.mode = self.mode, "oracle"
        try:
            super().bind(env)
        finally:
            self.mode = mode
        return self

    def measure(self, obs, info) -> dict[str, float]:
        """Nothing to measure.

        Parameters
        ----------
        obs : ndarray
            The observation (unused).
        info : mapping or None
            The step's info (unused).

        Returns
        -------
        dict
            Empty.
        """
        return {}

    def command(self, m: Mapping[str, float]) -> float:
        lo, hi = self.current_range_a
        if self.current_a == "softest":
            return lo
        if self.current_a == "hardest":
            return hi
        return float(self.current_a)


# ---------------------------------------------------------------------------------------
# On-off laws
# ---------------------------------------------------------------------------------------
#: Deflection-rate dead band of the on-off laws [m/s]: below it they stay soft [est: the
#: noise floor of an estimated deflection rate; without it a car at rest on a flat road
#: makes the laws switch on the sign of round-off].
ONOFF_DEADBAND_M_S = 1.0e-3


class _OnOff(Controller):
    """The "hard" current when :meth:`switch` is true, else the "soft" one.

    Within the dead band ``|v| < ONOFF_DEADBAND_M_S`` the law stays soft.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    low_current_a, high_current_a : float, optional
        The soft and hard currents [A]; default the ends ``i_min`` and ``i_max`` of the
        bound env's current range (docs/model.md §7).  Given, they must lie in that range
        with ``low < high`` (checked at :meth:`bind`).  A hard current below ``i_max``
        gives up part of the valve's force range for smaller force steps at each switch
        (:mod:`controllers.tune` searches it for ADD and SH-ADD).
    """

    def __init__(self, mode: str = "oracle", name: str | None = None, *,
                 low_current_a: float | None = None,
                 high_current_a: float | None = None) -> None:
        super().__init__(mode, name)
        for key, val in (("low_current_a", low_current_a), ("high_current_a", high_current_a)):
            if val is not None and not math.isfinite(float(val)):
                raise ValueError(f"{type(self).__name__}: {key} = {val!r} must be finite")
        self.low_current_a = low_current_a
        self.high_current_a = high_current_a
        self._levels = self.current_range_a

    def _setup(self, env) -> None:
        lo, hi = self.current_range_a
        soft = lo if self.low_current_a is None else float(self.low_current_a)
        hard = hi if self.high_current_a is None else float(self.high_current_a)
        if not lo <= soft < hard <= hi:
            raise ValueError(
                f"{self.name}: need i_min <= low_current_a < high_current_a <= i_max, got "
                f"low_current_a = {soft} A, high_current_a = {hard} A on the range "
                f"[{lo}, {hi}] A")
        self._levels = (soft, hard)

    def switch(self, m: Mapping[str, float]) -> bool:  # pragma: no cover - abstract
        """True for the hard current.

        Parameters
        ----------
        m : mapping of str to float
            The measurements (:meth:`~controllers.base.Controller.measure`), SI units.
        """
        raise NotImplementedError

    def command(self, m: Mapping[str, float]) -> float:
        soft, hard = self._levels
        if abs(m["deflection_rate"]) < ONOFF_DEADBAND_M_S:
            return soft
        return hard if self.switch(m) else soft


class SkyhookOnOff(_OnOff):
    """On-off skyhook (Karnopp 1974): hardest if ``z_s' v > 0`` else softest.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    low_current_a, high_current_a : float, optional
        Soft and hard currents [A]; default ``i_min`` and ``i_max`` (as every on-off law).
    """

    label = "skyhook_onoff"
    needs = ("body_velocity", "deflection_rate")

    def switch(self, m: Mapping[str, float]) -> bool:
        return m["body_velocity"] * m["deflection_rate"] > 0.0


class GroundhookOnOff(_OnOff):
    """On-off groundhook (Valasek 1997): hardest if ``-z_u' v > 0`` else softest.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    low_current_a, high_current_a : float, optional
        Soft and hard currents [A]; default ``i_min`` and ``i_max`` (as every on-off law).
    """

    label = "groundhook_onoff"
    needs = ("wheel_velocity", "deflection_rate")

    def switch(self, m: Mapping[str, float]) -> bool:
        return -m["wheel_velocity"] * m["deflection_rate"] > 0.0


class ADD(_OnOff):
    """Acceleration-driven damping (Savaresi 2005): hardest if ``z_s'' v > 0``.

    ``z_s''`` is the measured acceleration of the previous sample (the observation or
    ``info`` of the last step), which breaks the algebraic loop of docs/model.md §7.

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    low_current_a, high_current_a : float, optional
        Soft and hard currents [A]; default ``i_min`` and ``i_max`` (as every on-off law).
    """

    label = "add"
    needs = ("body_acceleration", "deflection_rate")

    def switch(self, m: Mapping[str, float]) -> bool:
        return m["body_acceleration"] * m["deflection_rate"] > 0.0


class MixedSHADD(_OnOff):
    """Mixed skyhook-ADD (Savaresi & Spelta 2007).

    ADD where ``z_s''^2 - a^2 z_s'^2 > 0`` (above the crossover ``a``), skyhook otherwise.

    Parameters
    ----------
    crossover_rad_s : float, optional
        ``a`` [rad/s]; default :func:`sh_add_crossover` of the bound car.
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    low_current_a, high_current_a : float, optional
        Soft and hard currents [A] (as :class:`ADD`).
    """

    label = "sh_add"
    needs = ("body_acceleration", "body_velocity", "deflection_rate")

    def __init__(self, crossover_rad_s: float | None = None, mode: str = "oracle",
                 name: str | None = None, *, low_current_a: float | None = None,
                 high_current_a: float | None = None) -> None:
        super().__init__(mode, name, low_current_a=low_current_a,
                         high_current_a=high_current_a)
        self._crossover_arg = crossover_rad_s
        self.crossover_rad_s = crossover_rad_s

    def _setup(self, env) -> None:
        super()._setup(env)
        self.crossover_rad_s = _gain(self._crossover_arg, sh_add_crossover, self.car)

    def switch(self, m: Mapping[str, float]) -> bool:
        acc, vs, v = m["body_acceleration"], m["body_velocity"], m["deflection_rate"]
        if acc * acc - (self.crossover_rad_s * vs) ** 2 > 0.0:
            return acc * v > 0.0
        return vs * v > 0.0


# ---------------------------------------------------------------------------------------
# Force laws through the inverse valve map
# ---------------------------------------------------------------------------------------
class ForceLaw(Controller):
    """A law that yields a desired damper force [N], tracked through the inverse map.

    Subclasses implement :meth:`desired_force`; the command is
    ``InverseValveMap.current(F, v)`` at the measured deflection rate ``v`` (saturated to
    the reachable band, softest for non-dissipative requests).

    Parameters
    ----------
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    """

    def _setup(self, env) -> None:
        self.inverse_map = InverseValveMap.from_env(env)
        self._setup_force(env)

    def _setup_force(self, env) -> None:
        """Derive the force law's parameters (subclasses)."""

    def desired_force(self, m: Mapping[str, float]) -> float:  # pragma: no cover
        """Desired damper force [N], positive resists extension.

        Parameters
        ----------
        m : mapping of str to float
            The measurements (:meth:`~controllers.base.Controller.measure`), SI units.
        """
        raise NotImplementedError

    def command(self, m: Mapping[str, float]) -> float:
        self.last_force_request_n = f = float(self.desired_force(m))
        return self.inverse_map.current(f, m["deflection_rate"])


class ForceTracking(ForceLaw):
    """Any force law given as a function, tracked through the inverse valve map.

    Parameters
    ----------
    force_fn : callable
        ``force_fn(measurements) -> F`` [N], positive resists extension.
    needs : sequence of str
        Measurements ``force_fn`` reads (``deflection_rate`` is always added).
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    """

    label = "force_tracking"

    def __init__(self, force_fn: Callable[[Mapping[str, float]], float],
                 needs: Sequence[str], mode: str = "oracle", name: str | None = None) -> None:
        self.needs = tuple(dict.fromkeys((*needs, "deflection_rate")))
        self.force_fn = force_fn
        super().__init__(mode, name)

    def desired_force(self, m: Mapping[str, float]) -> float:
        return float(self.force_fn(m))


class SkyhookContinuous(ForceLaw):
    """Clipped (continuous) skyhook: ``F = c_sky z_s'`` when ``z_s' v > 0``, else softest.

    Parameters
    ----------
    c_sky_n_s_per_m : float, optional
        Skyhook gain [N s/m]; default :func:`body_critical_damping`.
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    """

    label = "skyhook"
    needs = ("body_velocity", "deflection_rate")

    def __init__(self, c_sky_n_s_per_m: float | None = None, mode: str = "oracle",
                 name: str | None = None) -> None:
        super().__init__(mode, name)
        self._c_arg = c_sky_n_s_per_m
        self.c_sky_n_s_per_m = c_sky_n_s_per_m

    def _setup_force(self, env) -> None:
        self.c_sky_n_s_per_m = _gain(self._c_arg, body_critical_damping, self.car)

    def desired_force(self, m: Mapping[str, float]) -> float:
        return _skyhook_force(self.c_sky_n_s_per_m, m["body_velocity"], m["deflection_rate"])


class GroundhookContinuous(ForceLaw):
    """Continuous groundhook: ``F = -c_gnd z_u'`` when ``-z_u' v > 0``, else softest.

    Parameters
    ----------
    c_gnd_n_s_per_m : float, optional
        Groundhook gain [N s/m]; default :func:`wheel_critical_damping`.
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    """

    label = "groundhook"
    needs = ("wheel_velocity", "deflection_rate")

    def __init__(self, c_gnd_n_s_per_m: float | None = None, mode: str = "oracle",
                 name: str | None = None) -> None:
        super().__init__(mode, name)
        self._c_arg = c_gnd_n_s_per_m
        self.c_gnd_n_s_per_m = c_gnd_n_s_per_m

    def _setup_force(self, env) -> None:
        self.c_gnd_n_s_per_m = _gain(self._c_arg, wheel_critical_damping, self.car)

    def desired_force(self, m: Mapping[str, float]) -> float:
        return _groundhook_force(self.c_gnd_n_s_per_m, m["wheel_velocity"],
                                 m["deflection_rate"])


class HybridSkyGround(ForceLaw):
    """Hybrid skyhook-groundhook (Ahmadian): ``F = alpha F_sky + (1 - alpha) F_gnd``.

    ``F_sky = c_sky z_s'`` when ``z_s' v > 0`` else 0; ``F_gnd = -c_gnd z_u'`` when
    ``-z_u' v > 0`` else 0 (each term is dissipative on its own, so their blend is too).

    Parameters
    ----------
    alpha : float
        Blend in [0, 1]: 1 = skyhook, 0 = groundhook; default 0.5.
    c_sky_n_s_per_m, c_gnd_n_s_per_m : float, optional
        Gains [N s/m]; defaults as :class:`SkyhookContinuous`, :class:`GroundhookContinuous`.
    mode : {"oracle", "sensors"}
        Where measurements come from (:class:`~controllers.base.Controller`).
    name : str, optional
        Label in the harness tables; default the class's ``label``.
    """

    label = "hybrid"
    needs = ("body_velocity", "wheel_velocity", "deflection_rate")

    def __init__(self, alpha: float = 0.5, c_sky_n_s_per_m: float | None = None,
                 c_gnd_n_s_per_m: float | None = None, mode: str = "oracle",
                 name: str | None = None) -> None:
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha = {alpha!r} must be in [0, 1]")
        self.alpha = float(alpha)
        if name is None and alpha != 0.5:
            name = f"hybrid_{alpha:g}" + ("" if mode == "oracle" else "[sensors]")
        super().__init__(mode, name)
        self._cs, self._cg = c_sky_n_s_per_m, c_gnd_n_s_per_m
        self.c_sky_n_s_per_m = c_sky_n_s_per_m
        self.c_gnd_n_s_per_m = c_gnd_n_s_per_m

    def _setup_force(self, env) -> None:
        self.c_sky_n_s_per_m = _gain(self._cs, body_critical_damping, self.car)
        self.c_gnd_n_s_per_m = _gain(self._cg, wheel_critical_damping, self.car)

    def desired_force(self, m: Mapping[str, float]) -> float:
        vs, vu, v = m["body_velocity"], m["wheel_velocity"], m["deflection_rate"]
        f_sky = _skyhook_force(self.c_sky_n_s_per_m, vs, v)
        f_gnd = _groundhook_force(self.c_gnd_n_s_per_m, vu, v)
        return self.alpha * f_sky + (1.0 - self.alpha) * f_gnd
