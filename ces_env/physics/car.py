"""Quarter-car parameters, named presets and the linear model for python-control.

Equations (docs/model.md §4), z up positive, deflection ``z_s - z_u`` positive in extension::

    m_s z_s'' = -k_s (z_s - z_u) - F_d
    m_u z_u'' =  k_s (z_s - z_u) + F_d - k_t (z_u - z_r) - c_t (z_u' - z_r')

The simulated states are deviations from the static equilibrium on a flat road (gravity,
spring preload, static gas force and static tyre compression cancel there), so the tyre
force above is the *dynamic* tyre force; the total tyre load is ``(m_s + m_u) g`` plus it.
A unilateral tyre cannot pull: its total load is limited to ``>= 0`` (lift-off).

This module holds no integrator: the coupled car, damper and valve are integrated by
:mod:`ces_env.physics.system_kernel` (front end :mod:`ces_env.physics.system`).
:func:`quarter_car_ss` is the same car, linear, as a ``control.StateSpace``: the reference
for the ``linear`` fidelity and the plant of the LQR designs.  May import numpy,
python-control (lazily) and :mod:`ces_env.common.validation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ces_env.common.validation import (
    Bool,
    Real,
    ValidationTypeError,
    check_fields,
    choice,
    real,
    replace_fields,
)

GRAVITY_M_S2 = 9.80665  #: standard gravity [std: ISO 80000-3]


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter-car masses, stiffnesses and tyre (docs/model.md §4).

    Attributes
    ----------
    sprung_mass_kg : float
        Body mass per corner [kg], 400 kg [std: the common benchmark set of docs/model.md §4].
    unsprung_mass_kg : float
        Wheel, hub and brake [kg], 50 kg [std, same set].
    spring_rate_n_per_m : float
        Suspension spring rate at the wheel [N/m], 20 kN/m [std, same set].
    tyre_rate_n_per_m : float
        Tyre vertical stiffness [N/m], 250 kN/m [std, same set].
    tyre_damping_n_s_per_m : float
        Tyre damping [N s/m], 0 N s/m [std: the benchmark set has none; 500 N s/m in the
        ``light`` preset].
    unilateral_tyre : bool
        True (default): the tyre cannot pull, the total load is clipped at zero and a
        lift-off is flagged [std: docs/model.md §4 calls it the realistic option].  False:
        the linear tyre of the textbook model.

    Allowed ranges (wide, to refuse only the unphysical): sprung mass [1, 1e5] kg,
    unsprung mass [0.1, 1e4] kg, spring rate [1, 1e8] N/m, tyre rate [100, 1e9] N/m, tyre
    damping [0, 1e6] N s/m; ``unilateral_tyre`` only True or False.
    """

    sprung_mass_kg: float = 400.0
    unsprung_mass_kg: float = 50.0
    spring_rate_n_per_m: float = 20.0e3
    tyre_rate_n_per_m: float = 250.0e3
    tyre_damping_n_s_per_m: float = 0.0
    unilateral_tyre: bool = True

    def __post_init__(self) -> None:
        check_fields(self, {
            "sprung_mass_kg": Real(1.0, 1.0e5), "unsprung_mass_kg": Real(0.1, 1.0e4),
            "spring_rate_n_per_m": Real(1.0, 1.0e8), "tyre_rate_n_per_m": Real(100.0, 1.0e9),
            "tyre_damping_n_s_per_m": Real(0.0, 1.0e6), "unilateral_tyre": Bool(),
        })

    @property
    def static_tyre_load_n(self) -> float:
        """Static wheel load (m_s + m_u) g [N]."""
        return (self.sprung_mass_kg + self.unsprung_mass_kg) * GRAVITY_M_S2

    @property
    def body_frequency_hz(self) -> float:
        """Undamped body mode, sqrt(k_s k_t / (k_s + k_t) / m_s) / 2 pi [Hz]."""
        k = self.spring_rate_n_per_m * self.tyre_rate_n_per_m / (
            self.spring_rate_n_per_m + self.tyre_rate_n_per_m)
        return float(np.sqrt(k / self.sprung_mass_kg) / (2 * np.pi))

    @property
    def wheel_hop_frequency_hz(self) -> float:
        """Undamped wheel-hop mode, sqrt((k_s + k_t) / m_u) / 2 pi [Hz]."""
        return float(np.sqrt((self.spring_rate_n_per_m + self.tyre_rate_n_per_m)
                             / self.unsprung_mass_kg) / (2 * np.pi))

    def replace(self, **changes: Any) -> QuarterCarParams:
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            New field values, by field name.

        Returns
        -------
        QuarterCarParams

        Raises
        ------
        ValueError
            An unknown field name (the message lists them).
        """
        return replace_fields(self, changes)


#: Named parameter sets of docs/model.md §4.
CAR_PRESETS: dict[str, QuarterCarParams] = {
    "benchmark": QuarterCarParams(),
    "renault_megane": QuarterCarParams(sprung_mass_kg=315.0, unsprung_mass_kg=37.5,
                                       spring_rate_n_per_m=29.5e3, tyre_rate_n_per_m=208.0e3),
    "light": QuarterCarParams(sprung_mass_kg=250.0, unsprung_mass_kg=30.0,
                              spring_rate_n_per_m=20.0e3, tyre_rate_n_per_m=250.0e3,
                              tyre_damping_n_s_per_m=500.0),
}


def car_preset(name: str) -> QuarterCarParams:
    """A named quarter car.

    Parameters
    ----------
    name : str
        A key of :data:`CAR_PRESETS`; an unknown name raises ValueError.

    Returns
    -------
    QuarterCarParams
    """
    return CAR_PRESETS[choice("car preset", name, tuple(sorted(CAR_PRESETS)))]


#: State order of :func:`quarter_car_matrices` (deviation from static equilibrium).
LINEAR_STATES = ("deflection_m", "body_velocity_m_s", "tyre_deflection_m",
                 "wheel_velocity_m_s")
#: Output order of :func:`quarter_car_matrices`.
LINEAR_OUTPUTS = ("body_acceleration_m_s2", "tyre_force_dynamic_n", "deflection_m",
                  "deflection_rate_m_s", "body_velocity_m_s", "wheel_velocity_m_s")


def quarter_car_matrices(car: QuarterCarParams, damping_n_s_per_m: float = 0.0,
                         extra_stiffness_n_per_m: float = 0.0):
    """A, B, C, D of the linear quarter car (docs/model.md §4).

    States ``x = [z_s - z_u, z_s', z_u - z_r, z_u']`` (:data:`LINEAR_STATES`); inputs
    ``u = [z_r', F_a]``: road vertical velocity [m/s] and an actuator force [N] acting
    like the damper force (positive resists extension: it pushes the body down and the
    wheel up, docs/model.md §4); outputs :data:`LINEAR_OUTPUTS`.  ``tyre_force_dynamic_n``
    is the change of tyre *load* (+ = more load), ``-F_t`` in docs/model.md §4's sign, the
    same convention as the simulation's output of that name.  The damper is ``c v``
    plus ``extra_stiffness`` (e.g. the gas spring) in parallel with the main spring.

    Road *velocity* is the input so that no derivative of ``z_r`` is needed with tyre
    damping; the response to road height is the one to ``z_r'`` times ``s``.

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    damping_n_s_per_m : float
        Linear damper rate ``c`` [N s/m].
    extra_stiffness_n_per_m : float
        Stiffness in parallel with the main spring, e.g. the gas spring [N/m].

    Returns
    -------
    a, b, c, d : ndarray
        The state-space matrices (4x4, 4x2, 6x4, 6x2).
    """
    if not isinstance(car, QuarterCarParams):
        raise ValidationTypeError("car", car, "must be a QuarterCarParams")
    c = real("damping_n_s_per_m", damping_n_s_per_m)
    extra = real("extra_stiffness_n_per_m", extra_stiffness_n_per_m)
    ms, mu = car.sprung_mass_kg, car.unsprung_mass_kg
    ks = car.spring_rate_n_per_m + extra
    kt, ct = car.tyre_rate_n_per_m, car.tyre_damping_n_s_per_m
    a = np.array([
        [0.0, 1.0, 0.0, -1.0],
        [-ks / ms, -c / ms, 0.0, c / ms],
        [0.0, 0.0, 0.0, 1.0],
        [ks / mu, c / mu, -kt / mu, -(c + ct) / mu],
    ])
    b = np.array([
        [0.0, 0.0],
        [0.0, -1.0 / ms],
        [-1.0, 0.0],
        [ct / mu, 1.0 / mu],
    ])
    c_out = np.array([
        a[1],
        [0.0, 0.0, -kt, -ct],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, -1.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])
    d = np.array([
        b[1],
        [ct, 0.0],
        [0.0, 0.0],
        [0.0, 0.0],
        [0.0, 0.0],
        [0.0, 0.0],
    ])
    return a, b, c_out, d


def quarter_car_ss(car: QuarterCarParams, damping_n_s_per_m: float = 0.0,
                   extra_stiffness_n_per_m: float = 0.0):
    """The linear quarter car as a ``control.StateSpace`` (see :func:`quarter_car_matrices`).

    Inputs are named ``road_velocity`` and ``actuator_force``; outputs and states carry
    the names of :data:`LINEAR_OUTPUTS` and :data:`LINEAR_STATES`.

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    damping_n_s_per_m : float
        Linear damper rate ``c`` [N s/m].
    extra_stiffness_n_per_m : float
        Stiffness in parallel with the main spring, e.g. the gas spring [N/m].

    Returns
    -------
    control.StateSpace
    """
    import control

    a, b, c, d = quarter_car_matrices(car, damping_n_s_per_m, extra_stiffness_n_per_m)
    return control.ss(a, b, c, d, inputs=["road_velocity", "actuator_force"],
                      outputs=list(LINEAR_OUTPUTS), states=list(LINEAR_STATES))


def road_transmissibility(car: QuarterCarParams, freq_hz, damping_n_s_per_m: float,
                          extra_stiffness_n_per_m: float = 0.0) -> dict[str, np.ndarray]:
    """Complex frequency responses of every output to road *height* [per m of road].

    Computed from :func:`quarter_car_ss` with ``control.frequency_response`` (road
    velocity input) times ``j omega``.

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    freq_hz : array_like
        Frequencies, finite and > 0 [Hz].
    damping_n_s_per_m : float
        Linear damper rate ``c`` [N s/m].
    extra_stiffness_n_per_m : float
        Stiffness in parallel with the main spring, e.g. the gas spring [N/m].

    Returns
    -------
    dict of str to ndarray
        One complex response per output, keyed by :data:`LINEAR_OUTPUTS`.
    """
    import control

    f = np.atleast_1d(np.asarray(freq_hz, float))
    if np.any(~np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("freq_hz must be finite and > 0 [Hz]")
    sys = quarter_car_ss(car, damping_n_s_per_m, extra_stiffness_n_per_m)
    w = 2 * np.pi * f
    resp = control.frequency_response(sys[:, 0], w)
    h = np.asarray(resp.complex).reshape(len(LINEAR_OUTPUTS), -1) * (1j * w)
    return {name: h[k] for k, name in enumerate(LINEAR_OUTPUTS)}
