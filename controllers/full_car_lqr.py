"""The clipped LQR on the full car: relative coordinates, the warp-free design, the law.

The design plant is the linear full car of :func:`ces_env.physics.full_car.full_car_abcd`
(the matrices of ``full_car_ss``, with the per-corner actuator force inputs) in relative
coordinates (:func:`relative_full_car_model`), without the uncontrollable road warp
(:func:`warp_free_design`); the cost is the quarter car's of :mod:`controllers.lqr` per
corner and body mode (:func:`full_car_lqr_weights`); :class:`FullCarClippedLQR` realises
``F = -K r`` through the inverse valve maps of :mod:`controllers.full_car`.

The force weight is not a regulariser here.  The warp pattern of the four corner forces
(``(t_r, -t_r, -t_f, t_f)``) moves no body coordinate, so the comfort term puts no price
on it; ``w_f`` is its only price, and the warp gain grows without bound as ``w_f -> 0``
(like ``1 / sqrt(w_f)`` in the cheap-control limit).  The first design's ``w_f = 0.01``
(meant only to make ``R`` invertible) asked for forces of about 4 kN r.m.s. per corner on
a class C road at 20 m/s (training road 1000000, 3 s), far outside the valve's band: the
clipped law sat near the hardest current (0.86 A mean) and rode 20-58 % worse than the
best constant.  The defaults (:data:`TUNED_WEIGHTS`) are tuned on training roads by
``benchmarks/full_car_lqr_tune.py`` (record: ``controllers/data/full_car_lqr_weights.json``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ces_env.physics.full_car import CORNERS, FullCarParams, full_car_abcd
from controllers.full_car import FullCarForceLaw

#: ISO 2631-1:1997 clause 8.2.3 comfort factors of the seat's pitch and roll [m/rad]: the
#: lengths that turn the LQR's pitch and roll accelerations into comfort terms.
PITCH_COMFORT_LENGTH_M = 0.40
ROLL_COMFORT_LENGTH_M = 0.63

#: The law's default weights: ``comfort_weight`` 1 (only ratios matter) and the others
#: tuned on 8 training roads (class C, 20 m/s, ``map`` corners, seeds 1000000-1000007, none
#: of the reserved test roads) by
#: ``PYTHONPATH=. nice -n 10 .venv/bin/python benchmarks/full_car_lqr_tune.py
#: --out controllers/data/full_car_lqr_weights.json``; that file records the search and
#: ``tests/test_full_car_laws.py`` checks that it and these values agree.
TUNED_WEIGHTS: dict[str, float] = {
    "comfort_weight": 1.0, "road_holding_weight": 0.31622776601683794, "travel_weight": 10.0,
    "force_weight": 10.0}
#: The record of the search that chose :data:`TUNED_WEIGHTS` (package data).
TUNED_WEIGHTS_FILE = "data/full_car_lqr_weights.json"

#: Relative-coordinate states of :func:`relative_full_car_model`, in order.
RELATIVE_STATES: tuple[str, ...] = (
    tuple(f"deflection_{c}_m" for c in CORNERS)
    + tuple(f"tyre_deflection_{c}_m" for c in CORNERS)
    + ("heave_rate_m_s", "pitch_rate_rad_s", "roll_rate_rad_s")
    + tuple(f"wheel_velocity_{c}_m_s" for c in CORNERS))

# ---------------------------------------------------------------------------------------
# Clipped LQR on the full car
# ---------------------------------------------------------------------------------------
def _relative_maps(car: FullCarParams) -> tuple[np.ndarray, np.ndarray]:
    """``P`` (15, 14) and ``Q`` (15, 4) of ``r = P x + Q z_r`` (RELATIVE_STATES)."""
    a_t = np.zeros((4, 7))
    pos = np.array(car.corner_positions_m)
    a_t[:, 0], a_t[:, 1], a_t[:, 2] = 1.0, -pos[:, 0], pos[:, 1]
    a_t[:, 3:] = -np.eye(4)
    e = np.hstack([np.zeros((4, 3)), np.eye(4)])
    p = np.zeros((15, 14))
    p[0:4, :7] = a_t
    p[4:8, :7] = e
    p[8:15, 7:] = np.eye(7)
    q = np.zeros((15, 4))
    q[4:8] = -np.eye(4)
    return p, q


def _in_relative(p: np.ndarray, q: np.ndarray, lhs_x: np.ndarray, lhs_z: np.ndarray,
                 what: str) -> np.ndarray:
    """``X`` with ``X [P Q] = [lhs_x lhs_z]`` (exact, checked)."""
    pq = np.hstack([p, q])
    rhs = np.hstack([lhs_x, lhs_z])
    x = rhs @ np.linalg.pinv(pq)
    err = np.max(np.abs(x @ pq - rhs)) / max(1.0, np.max(np.abs(rhs)))
    if err > 1e-8:  # pragma: no cover - a model that depends on absolute positions
        raise RuntimeError(f"relative_full_car_model: {what} is not a function of the "
                           f"relative coordinates (residual {err:.2e})")
    return x


def relative_full_car_model(car: FullCarParams, gas_stiffness_n_per_m: float = 0.0
                            ) -> dict[str, np.ndarray]:
    """The linear full car in relative coordinates, from :func:`full_car_abcd`.

    States ``r`` (:data:`RELATIVE_STATES`): the four deflections ``d_i``, the four tyre
    deflections ``z_u,i - z_r,i``, the body's heave, pitch and roll rates and the four
    wheel velocities; ``r = P x + Q z_r`` with ``x`` the states of
    :func:`ces_env.physics.full_car.full_car_abcd`.  The forces depend on the positions
    only through the deflections (springs, bars) and tyre deflections, so ``r' = A_r r +
    B_v z_r' + B_f F`` exactly: ``A_r [P Q] = [P A, P B_z]`` (solved and checked).  Like
    the quarter car's design plant (:mod:`controllers.lqr`) the road's absolute height
    drops out, and a controller on ``r`` does not fight a long road wave.

    Parameters
    ----------
    car : FullCarParams
        The car.
    gas_stiffness_n_per_m : float
        The damper's gas spring in parallel with each corner's spring [N/m].

    Returns
    -------
    dict of str to ndarray
        ``a`` (15, 15), ``b_road_velocity`` (15, 4), ``b_force`` (15, 4); and the cost
        outputs in ``r``: ``acc_c`` (3, 15) and ``acc_d`` (3, 4) (heave [m/s^2], pitch
        and roll [rad/s^2] accelerations), ``tyre_c`` (4, 15) (dynamic tyre loads [N]),
        ``deflection_c`` (4, 15) [m].
    """
    a, b, c, d = full_car_abcd(car, 0.0, gas_stiffness_n_per_m)
    p, q = _relative_maps(car)
    road, road_v, force = slice(0, 4), slice(4, 8), slice(8, 12)
    a_r = _in_relative(p, q, p @ a, p @ b[:, road], "the state derivative")
    b_v = p @ b[:, road_v] + q
    b_f = p @ b[:, force]
    acc_c = _in_relative(p, q, c[0:3], d[0:3, road], "the body accelerations")
    tyre_c = _in_relative(p, q, c[14:18], d[14:18, road], "the tyre loads")
    defl_c = _in_relative(p, q, c[6:10], d[6:10, road], "the deflections")
    return {"a": a_r, "b_road_velocity": b_v, "b_force": b_f, "acc_c": acc_c,
            "acc_d": d[0:3, force], "tyre_c": tyre_c, "deflection_c": defl_c}


def full_car_lqr_weights(car: FullCarParams, *, comfort_weight: float,
                         comfort_ref_m_s2: float, road_holding_weight: float,
                         travel_weight: float, travel_ref_m: float, force_weight: float,
                         gas_stiffness_n_per_m: float = 0.0
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Q, R, N of the full-car LQR, the quarter car's cost per corner and body mode.

    ``J = integral( w_c (z''^2 + (l_p theta'')^2 + (l_r phi'')^2) / a_ref^2
    + (1/4) sum_i [w_rh (F_t,i / F_0,i)^2 + w_t (d_i / x_bump)^2 + w_f (F_i / F_0,i)^2] )
    dt`` with ``l_p = 0.40`` and ``l_r = 0.63`` m/rad (ISO 2631-1 clause 8.2.3's seat
    factors of pitch and roll) and ``F_0,i`` the static wheel loads.  The corner terms
    are means over the corners, so in the decoupled limit (docs/model.md §14) the heave
    part of the problem is the quarter car's of :mod:`controllers.lqr` exactly.  The
    force weight must be > 0: the warp pattern of the four forces moves no body
    coordinate, so without it ``R`` is singular.

    Parameters
    ----------
    car : FullCarParams
        The car.
    comfort_weight, road_holding_weight, travel_weight, force_weight : float
        ``w_c``, ``w_rh``, ``w_t``, ``w_f`` [-]; ``w_f > 0``.
    comfort_ref_m_s2 : float
        ``a_ref`` [m/s^2].
    travel_ref_m : float
        ``x_bump`` [m].
    gas_stiffness_n_per_m : float
        The damper's gas spring [N/m].

    Returns
    -------
    q : ndarray (15, 15)
    r : ndarray (4, 4)
    n : ndarray (15, 4)
    model : dict
        :func:`relative_full_car_model`.
    """
    if not force_weight > 0:
        raise ValueError(f"force_weight = {force_weight!r} [-] must be > 0 (the warp "
                         "pattern of the corner forces moves no body coordinate: R is "
                         "singular without it)")
    mod = relative_full_car_model(car, gas_stiffness_n_per_m)
    f0 = np.array(car.static_wheel_loads_n)
    scale = np.array([1.0, PITCH_COMFORT_LENGTH_M, ROLL_COMFORT_LENGTH_M])
    wc = comfort_weight / comfort_ref_m_s2 ** 2
    cz = np.vstack([scale[:, None] * mod["acc_c"], mod["tyre_c"], mod["deflection_c"],
                    np.zeros((4, 15))])
    dz = np.vstack([scale[:, None] * mod["acc_d"], np.zeros((8, 4)), np.eye(4)])
    w = np.diag(np.concatenate([np.full(3, wc), road_holding_weight / (4.0 * f0 ** 2),
                                np.full(4, travel_weight / (4.0 * travel_ref_m ** 2)),
                                force_weight / (4.0 * f0 ** 2)]))
    qq, rr = cz.T @ w @ cz, dz.T @ w @ dz
    return 0.5 * (qq + qq.T), 0.5 * (rr + rr.T), cz.T @ w @ dz, mod


def warp_free_design(model: Mapping[str, np.ndarray], q: np.ndarray, n: np.ndarray,
                     car: FullCarParams) -> dict[str, np.ndarray]:
    """The LQR's design plant without the road's warp: 14 controllable states of 15.

    The warp of the corner heights ``w = l^T r = W (d + t)`` (``d`` the deflections, ``t``
    the tyre deflections, ``W = (t_r, -t_r, -t_f, t_f) / norm``, the pattern no rigid
    body has) is minus the road's warp, ``-W z_r``: its rate is the road's, whatever the
    forces (``l^T A_r = 0``, ``l^T B_f = 0``), so it is an uncontrollable integrator and
    the Riccati equation on all 15 states has no stabilising solution.  A constant road
    warp moves the static equilibrium to ``w e`` (``A_r e = 0``, ``l^T e = 1``: the car
    standing on a warped road); the design regulates about it: ``s = V^T (r - e l^T r)``
    with ``V`` an orthonormal basis of ``l^T r = 0``, which is invariant under ``A_r`` and
    holds ``B_f``'s range.

    Parameters
    ----------
    model : mapping
        :func:`relative_full_car_model`.
    q, n : ndarray
        The cost's ``Q`` (15, 15) and ``N`` (15, 4) (:func:`full_car_lqr_weights`).
    car : FullCarParams
        The car (its tracks give ``W``).

    Returns
    -------
    dict of str to ndarray
        ``a`` (14, 14), ``b_force`` (14, 4), ``q`` (14, 14), ``n`` (14, 4), ``projector``
        (14, 15: ``s = projector @ r``), ``warp`` (15,: ``l``) and ``equilibrium``
        (15,: ``e``).
    """
    import scipy.linalg

    tf, tr = car.track_front_m, car.track_rear_m
    w = np.array([tr, -tr, -tf, tf]) / math.hypot(math.hypot(tr, tr), math.hypot(tf, tf))
    ell = np.concatenate([w, w, np.zeros(7)])
    a_r, b_f = model["a"], model["b_force"]
    scale = np.abs(a_r).max()
    if (np.abs(ell @ a_r).max() > 1e-9 * scale
            or np.abs(ell @ b_f).max() > 1e-9 * np.abs(b_f).max()):  # pragma: no cover
        raise RuntimeError("warp_free_design: the road warp is not an uncontrollable "
                           "integrator of this model")
    e = scipy.linalg.null_space(a_r, rcond=1e-10)
    if e.shape[1] != 1:  # pragma: no cover
        raise RuntimeError(f"warp_free_design: A_r has {e.shape[1]} zero modes, expected 1")
    e = e[:, 0] / float(ell @ e[:, 0])
    v = scipy.linalg.null_space(ell[None, :])
    proj = v.T @ (np.eye(15) - np.outer(e, ell))
    return {"a": v.T @ a_r @ v, "b_force": v.T @ b_f, "q": 0.5 * (v.T @ q @ v + (v.T @ q @ v).T),
            "n": v.T @ n, "projector": proj, "warp": ell, "equilibrium": e}


class FullCarClippedLQR(FullCarForceLaw):
    """Clipped-optimal LQR on the full car: ``F = -K r``, clipped per corner.

    ``K`` from ``control.lqr`` on :func:`relative_full_car_model` (built from
    :func:`ces_env.physics.full_car.full_car_abcd`, the matrices of ``full_car_ss``, with
    the per-corner actuator force inputs and the damper's gas spring) with the weights of
    :func:`full_car_lqr_weights`, designed on the 14 controllable states of
    :func:`warp_free_design` (the road's warp is an uncontrollable integrator) and applied
    as ``K = K_s P`` to the 15 measured ones; each corner's request is then realised
    through the inverse valve map (softest where ``F_i v_i <= 0``, saturated elsewhere).

    The law reads the tyre deflections and wheel velocities, which a production car does
    not measure: on :class:`~controllers.full_car_measure.FullCarMeasurer` they are the
    true values (oracle), as every full-car law's inputs are; a deployable version needs
    an estimator (the quarter car's Kalman filter, :mod:`controllers.estimator`, has no
    full-car counterpart yet).  The design ignores the road's spectrum and the
    front-to-rear delay (state feedback on a white road velocity, as the quarter car's).

    Parameters
    ----------
    comfort_weight, road_holding_weight, travel_weight : float, optional
        ``w_c`` > 0, ``w_rh`` and ``w_t`` >= 0 [-], finite.  Default
        :data:`TUNED_WEIGHTS` (tuned on training roads, module docstring).
    force_weight : float, optional
        ``w_f`` [-], > 0: the only price of the warp pattern of the forces (module
        docstring).  Default :data:`TUNED_WEIGHTS`.
    name : str, optional
        Label; default ``lqr``.

    Attributes
    ----------
    gain : ndarray, shape (4, 15)
        ``K = K_s P`` [N per unit of each RELATIVE_STATES entry].
    reduced_gain : ndarray, shape (4, 14)
        ``K_s`` of ``control.lqr`` on the warp-free design.
    """

    label = "lqr"
    needs = ("deflection_m", "tyre_deflection_m", "heave_rate_m_s", "pitch_rate_rad_s",
             "roll_rate_rad_s", "wheel_velocity_m_s", "deflection_rate_m_s")

    def __init__(self, comfort_weight: float | None = None,
                 road_holding_weight: float | None = None, travel_weight: float | None = None,
                 force_weight: float | None = None, name: str | None = None) -> None:
        super().__init__(name)
        given = {"comfort_weight": comfort_weight, "road_holding_weight": road_holding_weight,
                 "travel_weight": travel_weight, "force_weight": force_weight}
        w = {k: float(TUNED_WEIGHTS[k] if v is None else v) for k, v in given.items()}
        for k, v in w.items():
            positive = k in ("comfort_weight", "force_weight")
            if not (math.isfinite(v) and (v > 0 if positive else v >= 0)):
                raise ValueError(f"{k} = {given[k]!r} [-] must be finite and "
                                 f"{'> 0' if positive else '>= 0'}")
        self._w = (w["comfort_weight"], w["road_holding_weight"], w["travel_weight"])
        self.force_weight = w["force_weight"]
        self.gain = np.full((4, 15), math.nan)

    def _setup_force(self, plant: Any) -> None:
        import control

        from ces_env.env.config import RewardConfig

        rw = RewardConfig()  # a_ref only (the env's comfort reference, 1 m/s^2)
        wc, wrh, wt = self._w
        self.weights = {"comfort": wc, "road_holding": wrh, "travel": wt,
                        "force": self.force_weight}
        self.q, self.r, self.n, self.model = full_car_lqr_weights(
            self.car, comfort_weight=wc, comfort_ref_m_s2=rw.comfort_ref_m_s2,
            road_holding_weight=wrh, travel_weight=wt,
            travel_ref_m=plant.damper.bump_clearance_m, force_weight=self.force_weight,
            gas_stiffness_n_per_m=plant.damper.gas_stiffness_n_per_m)
        self.design = warp_free_design(self.model, self.q, self.n, self.car)
        d = self.design
        k, _, _ = control.lqr(d["a"], d["b_force"], d["q"], self.r, d["n"])
        self.reduced_gain = np.asarray(k, float)
        self.gain = self.reduced_gain @ d["projector"]

    @staticmethod
    def state(m: Mapping[str, Any]) -> np.ndarray:
        """The relative state ``r`` from the measurements, (N, 15) or (15,).

        Parameters
        ----------
        m : mapping of str to array_like
            :data:`FULL_CAR_MEASUREMENTS`.

        Returns
        -------
        ndarray
            :data:`RELATIVE_STATES` order.
        """
        body = np.stack([np.asarray(m[k], float) for k in
                         ("heave_rate_m_s", "pitch_rate_rad_s", "roll_rate_rad_s")], axis=-1)
        return np.concatenate([np.asarray(m["deflection_m"], float),
                               np.asarray(m["tyre_deflection_m"], float), body,
                               np.asarray(m["wheel_velocity_m_s"], float)], axis=-1)

    def desired_forces(self, m: Mapping[str, Any]) -> np.ndarray:
        return -(self.state(m) @ self.gain.T)

    def describe(self) -> dict[str, Any]:
        """The law's parameters, for the report.

        Returns
        -------
        dict
            Name, class and the weights.
        """
        return {**super().describe(), **{f"{k}_weight": v for k, v in
                                         getattr(self, "weights", {}).items()}}
