"""Clipped-optimal control: an LQR force on the linear quarter car, through the valve.

Plant (docs/model.md §4): :func:`ces_env.physics.car.quarter_car_ss` with no viscous damping and the
damper's gas spring in parallel with the main spring, states
``x = [z_s - z_u, z_s', z_u - z_r, z_u']`` and the damper force ``F`` as the control
input (positive resists extension).  Cost, on the env's own reward terms
(:class:`ces_env.env.config.RewardConfig`)::

    J = integral( w_c (z_s'' / a_ref)^2 + w_rh (F_t / F_static)^2
                  + w_t ((z_s - z_u) / x_bump)^2 + w_f (F / F_static)^2 ) dt

``z_s''`` depends on ``F`` directly, so the cost has a cross term ``N``; with
``z = C_z x + D_z F`` and ``W = diag(w)``: ``Q = C_z^T W C_z``, ``R = D_z^T W D_z``,
``N = C_z^T W D_z``, and ``control.lqr(sys, Q, R, N)`` gives ``F = -K x``.  The comfort
term uses the unweighted acceleration (the Wk filter is not in the plant).  The default
force weight ``w_f`` is 0: the comfort term alone already makes ``R > 0``.

Clipping (clipped-optimal, docs/model.md §7): a request with ``F v <= 0`` maps to the
softest current; a dissipative one is saturated to the valve's reachable band at ``v``
and tracked by the inverse valve map (:mod:`controllers.inverse_map`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ces_env.physics.car import QuarterCarParams, quarter_car_matrices, quarter_car_ss
from controllers.laws import ForceLaw


def lqr_cost_output(car: QuarterCarParams, *, comfort_weight: float, comfort_ref_m_s2: float,
                    road_holding_weight: float, travel_weight: float, travel_ref_m: float,
                    force_weight: float = 0.0, gas_stiffness_n_per_m: float = 0.0):
    """The cost's outputs and weights: ``z = C_z x + D_z [z_r', F]``, ``W = diag(w)``.

    The integrand of the module docstring's cost is ``z^T W z``, with ``z = [z_s'', F_t,
    z_s - z_u, F]``.  :func:`lqr_weights` gives its force blocks; the preview LQR
    (:mod:`controllers.preview`) also needs the road-velocity column (the tyre damping
    ``c_t z_r'`` in ``F_t``).

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    comfort_weight, road_holding_weight, travel_weight, force_weight : float
        Weights ``w_c``, ``w_rh``, ``w_t``, ``w_f`` (dimensionless).
    comfort_ref_m_s2 : float
        ``a_ref`` [m/s^2].
    travel_ref_m : float
        ``x_bump`` [m] (bump clearance).
    gas_stiffness_n_per_m : float
        Gas-spring rate in parallel with the main spring [N/m].

    Returns
    -------
    cz : ndarray (4, 4)
        ``C_z``.
    dz : ndarray (4, 2)
        ``D_z``, columns road velocity ``z_r'`` and damper force ``F``.
    w : ndarray (4, 4)
        ``W = diag(w_c / a_ref^2, w_rh / F_static^2, w_t / x_bump^2, w_f / F_static^2)``.
    """
    _, _, c, d = quarter_car_matrices(car, 0.0, gas_stiffness_n_per_m)
    load = car.static_tyre_load_n
    cz = np.vstack([c[0], c[1], c[2], np.zeros(4)])
    dz = np.array([[d[0, 0], d[0, 1]], [d[1, 0], d[1, 1]], [d[2, 0], d[2, 1]], [0.0, 1.0]])
    w = np.diag([comfort_weight / comfort_ref_m_s2**2, road_holding_weight / load**2,
                 travel_weight / travel_ref_m**2, force_weight / load**2])
    return cz, dz, w


def lqr_weights(car: QuarterCarParams, *, comfort_weight: float, comfort_ref_m_s2: float,
                road_holding_weight: float, travel_weight: float, travel_ref_m: float,
                force_weight: float = 0.0, gas_stiffness_n_per_m: float = 0.0):
    """The LQR matrices Q, R, N of the module docstring.

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    comfort_weight, road_holding_weight, travel_weight, force_weight : float
        Weights ``w_c``, ``w_rh``, ``w_t``, ``w_f`` (dimensionless).
    comfort_ref_m_s2 : float
        ``a_ref`` [m/s^2].
    travel_ref_m : float
        ``x_bump`` [m] (bump clearance).
    gas_stiffness_n_per_m : float
        Gas-spring rate in parallel with the main spring [N/m].

    Returns
    -------
    q : ndarray (4, 4)
    r : ndarray (1, 1)
    n : ndarray (4, 1)
    """
    cz, dz2, w = lqr_cost_output(
        car, comfort_weight=comfort_weight, comfort_ref_m_s2=comfort_ref_m_s2,
        road_holding_weight=road_holding_weight, travel_weight=travel_weight,
        travel_ref_m=travel_ref_m, force_weight=force_weight,
        gas_stiffness_n_per_m=gas_stiffness_n_per_m)
    dz = dz2[:, 1:2]
    q = cz.T @ w @ cz
    r = dz.T @ w @ dz
    n = cz.T @ w @ dz
    if not r[0, 0] > 0:
        raise ValueError("the LQR force weight R is 0: give comfort_weight > 0 or "
                         "force_weight > 0")
    return q, r, n


class ClippedLQR(ForceLaw):
    """Clipped-optimal LQR (module docstring).

    Parameters
    ----------
    comfort_weight, road_holding_weight, travel_weight : float, optional
        Default: the bound env's :class:`ces_env.env.config.RewardConfig`.
    force_weight : float
        Weight on ``(F / F_static)^2``; default 0.
    mode, name : see :class:`~controllers.base.Controller`.

    Attributes
    ----------
    gain : ndarray, shape (1, 4)
        ``K`` of ``F = -K x`` [N/m, N s/m, N/m, N s/m].
    q, r, n : ndarray
        The LQR weights used.
    plant : control.StateSpace
        The design plant (inputs ``road_velocity``, ``actuator_force``).
    """

    label = "lqr"
    needs = ("deflection", "body_velocity", "tyre_deflection", "wheel_velocity",
             "deflection_rate")

    def __init__(self, comfort_weight: float | None = None,
                 road_holding_weight: float | None = None,
                 travel_weight: float | None = None, force_weight: float = 0.0,
                 mode: str = "oracle", name: str | None = None) -> None:
        super().__init__(mode, name)
        self._w = (comfort_weight, road_holding_weight, travel_weight)
        self.force_weight = float(force_weight)
        self.gain = None

    def _setup_force(self, env) -> None:
        import control

        cfg = env.config
        rw = cfg.reward
        wc, wrh, wt = (rw.comfort_weight if self._w[0] is None else self._w[0],
                       rw.road_holding_weight if self._w[1] is None else self._w[1],
                       rw.travel_weight if self._w[2] is None else self._w[2])
        self.weights = {"comfort": float(wc), "road_holding": float(wrh),
                        "travel": float(wt), "force": self.force_weight}
        kg = cfg.damper.gas_stiffness_n_per_m
        self.plant = quarter_car_ss(self.car, 0.0, kg)
        self.q, self.r, self.n = lqr_weights(
            self.car, comfort_weight=wc, comfort_ref_m_s2=rw.comfort_ref_m_s2,
            road_holding_weight=wrh, travel_weight=wt,
            travel_ref_m=cfg.damper.bump_clearance_m, force_weight=self.force_weight,
            gas_stiffness_n_per_m=kg)
        k, _, _ = control.lqr(self.plant.A, self.plant.B[:, 1:2], self.q, self.r, self.n)
        self.gain = np.asarray(k, float).reshape(1, 4)

    def desired_force(self, m: Mapping[str, float]) -> float:
        x = np.array([m["deflection"], m["body_velocity"], m["tyre_deflection"],
                      m["wheel_velocity"]])
        return float(-(self.gain @ x)[0])
