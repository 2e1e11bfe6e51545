"""Clipped-optimal LQR with road preview (Tomizuka 1976, Hac 1992), through the valve.

A look-ahead height sensor (:attr:`ces_env.env.config.SensorConfig.preview_distances_m`)
gives the road heights ``p(d) = z_r(s + d) - z_r(s)`` at distances ``d`` ahead of the
wheel, relative to the height under it (observation entries ``preview_<d>m``, after the
sensors).  :class:`PreviewLQR` is the optimal linear preview controller of Tomizuka
(1976, "Optimum linear preview control with application to vehicle suspension -
revisited", J. Dyn. Sys. Meas. Control 98) and Hac (1992, "Optimal linear preview control
of active vehicle suspension", Vehicle System Dynamics 21) on the linear quarter car,
designed in discrete time at the env's control period ``dt``, and clipped through the
inverse valve map exactly as :class:`~controllers.lqr.ClippedLQR` (it inherits it).

Plant.  :func:`ces_env.physics.car.quarter_car_matrices` (no viscous damping, the gas
spring in parallel, as :class:`~controllers.lqr.ClippedLQR`), states
``x = [z_s - z_u, z_s', z_u - z_r, z_u']`` relative to the road under the wheel, inputs
the road velocity ``w = z_r'`` and the damper force ``F``.  At speed ``V`` the road between
two samples ``V dt`` apart is a straight line (the env's road interpolant is linear), so
over control period ``k`` the road velocity is constant::

    w_k = (z_r(s_k + V dt) - z_r(s_k)) / dt

and a zero-order hold of both inputs is exact for ``w``.  Plant and cost are discretised
together (Van Loan's matrix exponential of ``[[-F^T, M], [0, F]] dt``, ``F = [[A, B], [0,
0]]``, ``M = [C_z D_z]^T W [C_z D_z]`` of :func:`~controllers.lqr.lqr_cost_output`: the
exact integral of the continuous cost of :mod:`controllers.lqr` over a period), giving
``x_{k+1} = Phi x_k + G_w w_k + G_u F_k`` and the stage cost ``[x; w; F]^T M_d [x; w; F]``.

Preview model.  ``Np = round(T_p / dt)`` road velocities ``w_k .. w_{k+Np-1}`` are known
(from the heights up to ``Np V dt`` ahead); the shift register ``xi = [x; w_k; ..;
w_{k+Np-1}]`` moves by one sample per period and the sample entering it, ``w_{k+Np}``, is
zero-mean white noise (no road model beyond the horizon).  White road velocity *is* an
ISO 8608 road of waviness 2 (docs/model.md §5; the Kalman filter of
:mod:`controllers.estimator` uses the same model), so the design is the optimal one on
those roads; and all coordinates are relative to the road under the wheel, so a road at
any mean height gives the same force.  The discrete LQR of the augmented system
(``control.dlqr`` with the cross term; checked in ``tests/test_preview.py``) has the
closed form of Tomizuka (1976): with ``P`` the Riccati solution of the plant alone,
``G = M_uu + G_u^T P G_u``, ``K_x = G^-1 (G_u^T P Phi + M_xu^T)`` and
``A_c = Phi - G_u K_x``::

    F_k = -K_x x_k - sum_{j=0}^{Np-1} K_j w_{k+j}
    K_0 = G^-1 (G_u^T P G_w + M_wu)
    K_j = G^-1 G_u^T (A_c^T)^(j-1) p_0,   p_0 = A_c^T P G_w + M_xw - K_x^T M_wu   (j >= 1)

``K_x`` is the discrete LQR of the plant without preview (the preview does not change the
feedback), and the preview gains decay like the closed loop, ``|K_j| ~ |A_c|^j``, so a
preview beyond a few closed-loop time constants buys nothing.  In previewed heights
``p_i = p(i V dt)`` (``p_0 = 0``), ``w_{k+j} = (p_{j+1} - p_j) / dt`` and::

    F_k = -K_x x_k - sum_{i=1}^{Np} H_i p_i,   H_i = (K_{i-1} - K_i) / dt,   K_Np = 0

(:attr:`PreviewLQR.height_gains` [N/m]).  The heights at ``i V dt`` are interpolated
linearly from the configured preview distances (``p(0) = 0`` by definition of the reading,
so distance 0 need not be configured); a sensor delay of ``d`` periods
(:attr:`~ces_env.env.config.SensorConfig.delay_steps`) is compensated by reading the
delayed preview ``d V dt`` further ahead, ``p_i = p'((d + i) V dt) - p'(d V dt)``.  The
whole map from the preview entries of the observation to the force is one precomputed
vector (:attr:`PreviewLQR.observation_gains`).

Car states: as :class:`~controllers.lqr.ClippedLQR`, the true states of ``info`` in
``oracle`` mode, the Kalman estimates in ``sensors`` mode (the filter does not use the
preview; the road velocity stays its process noise).  The preview is always read from
the observation (it is a sensor in both modes).  The gains are designed for the env
config's road speed ``road.speed_m_s``; an episode reset to another speed (reset option
``speed_m_s``) keeps them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.linalg import expm

from ces_env.common.validation import check_range
from controllers.lqr import ClippedLQR, lqr_cost_output

#: Default preview time [s]: 0.3 s [est].  Tomizuka (1976) and Hac (1992) show that the
#: benefit of preview saturates once the preview time exceeds the decay time of the
#: preview gains, which decay like the closed loop.  Here the decay is slow: the tuned
#: LQR weights (comfort-heavy, tyre load 0.3 % of it) leave the closed-loop wheel-hop
#: mode lightly damped (11 Hz, damping ratio 0.016 on the benchmark car), so the gains
#: ring at wheel hop for about 1.5 s and the linear model's cost keeps falling up to that
#: (``tests/test_preview.py``); on the valve, whose softest setting damps the wheel
#: anyway, the Wk comfort gain measured on the ``map`` fidelity (class C, 20 m/s, 3
#: roads of 3 s) grows from 2.7 % at 0.1 s to 4.6 % at 0.3 s and 5.2 % at 0.5 s, and no
#: further (4.7 % at 1 s): 0.3 s, 6 m ahead at 20 m/s, takes most of it within a
#: camera's range (docs/training.md, *Road preview*: the benchmark on the dynamic valve).
DEFAULT_PREVIEW_TIME_S = 0.3
#: Longest preview time accepted [s] (the gains are negligible long before).
MAX_PREVIEW_TIME_S = 5.0


def discretise_plant_and_cost(a: np.ndarray, b: np.ndarray, m: np.ndarray, dt: float):
    """Zero-order-hold discretisation of ``x' = A x + B v`` and of the cost ``[x; v]^T M
    [x; v]`` integrated over one period (Van Loan 1978, "Computing integrals involving
    the matrix exponential", IEEE TAC 23).

    Parameters
    ----------
    a : ndarray (n, n)
        ``A``.
    b : ndarray (n, m)
        ``B`` (every input held over the period).
    m : ndarray (n + m, n + m)
        Symmetric weight of the continuous cost rate.
    dt : float
        The period [s].

    Returns
    -------
    phi : ndarray (n, n)
        ``exp(A dt)``.
    gamma : ndarray (n, m)
        ``int_0^dt exp(A t) dt B``.
    m_d : ndarray (n + m, n + m)
        ``int_0^dt [x(t); v]^T M [x(t); v] dt`` as a quadratic form in ``[x_k; v_k]``.
    """
    n, nu = b.shape
    f = np.zeros((n + nu, n + nu))
    f[:n, :n] = a
    f[:n, n:] = b
    k = n + nu
    big = np.zeros((2 * k, 2 * k))
    big[:k, :k] = -f.T
    big[:k, k:] = m
    big[k:, k:] = f
    e = expm(big * dt)
    g22 = e[k:, k:]
    m_d = g22.T @ e[:k, k:]
    return g22[:n, :n], g22[:n, n:], 0.5 * (m_d + m_d.T)


def preview_gains(phi: np.ndarray, gamma_road: np.ndarray,
                  gamma_force: np.ndarray, m_d: np.ndarray,
                  n_preview: int):
    """The discrete preview LQR of the module docstring (Tomizuka's closed form).

    Parameters
    ----------
    phi : ndarray (n, n)
        Discrete plant matrix.
    gamma_road, gamma_force : ndarray (n,)
        Input vectors ``G_w``, ``G_u`` of the road velocity and of the force.
    m_d : ndarray (n + 2, n + 2)
        Stage cost over ``[x; w; F]`` (:func:`discretise_plant_and_cost`).
    n_preview : int
        ``Np``, the number of previewed road-velocity samples (>= 0).

    Returns
    -------
    k_x : ndarray (n,)
        State feedback [N per state unit].
    k_w : ndarray (Np,)
        Gains on ``w_k .. w_{k+Np-1}`` [N s/m].
    p : ndarray (n, n)
        The plant's Riccati solution.
    """
    import control

    g_w, g_u = np.asarray(gamma_road, float), np.asarray(gamma_force, float)
    n = phi.shape[0]
    mxx, mxw, mxu = m_d[:n, :n], m_d[:n, n], m_d[:n, n + 1]
    mwu, muu = m_d[n, n + 1], m_d[n + 1, n + 1]
    k, p, _ = control.dlqr(phi, g_u.reshape(n, 1), mxx, np.array([[muu]]),
                           mxu.reshape(n, 1))
    p = np.asarray(p, float)
    k_x = np.asarray(k, float).reshape(n)
    g = muu + g_u @ p @ g_u
    a_c = phi - np.outer(g_u, k_x)
    k_w = np.zeros(int(n_preview))
    if n_preview > 0:
        k_w[0] = (g_u @ p @ g_w + mwu) / g
        v = a_c.T @ p @ g_w + mxw - k_x * mwu
        for j in range(1, int(n_preview)):
            k_w[j] = (g_u @ v) / g
            v = a_c.T @ v
    return k_x, k_w, p


class PreviewLQR(ClippedLQR):
    """Clipped-optimal LQR with road preview (module docstring).

    Parameters
    ----------
    preview_time_s : float
        Preview time ``T_p`` [s], in [0, :data:`MAX_PREVIEW_TIME_S`]; default
        :data:`DEFAULT_PREVIEW_TIME_S` (0.3 s [est], the reason there).  0: the discrete
        LQR without preview (no preview sensor needed).  The bound env's preview sensors
        must reach ``(Np + delay_steps) V dt`` ahead, ``Np = round(T_p / dt)``.
    comfort_weight, road_holding_weight, travel_weight : float, optional
        Cost weights (:mod:`controllers.lqr`).  Default: the tuned clipped LQR's
        (entry ``lqr`` of ``controllers/data/tuned_gains.json``, read by
        :func:`controllers.tune.load_tuned_gains`: comfort 1, road holding 0.0032,
        travel 1.35 in the shipped file), so ``lqr_preview`` and the tuned ``lqr`` of
        :func:`controllers.default_laws` share one cost and differ only by the preview;
        a weight the file lacks (no file) is the bound env's reward weight, as
        :class:`~controllers.lqr.ClippedLQR`.
    force_weight : float
        Weight on ``(F / F_static)^2``; default 0.
    mode, name : see :class:`~controllers.base.Controller`.

    Attributes
    ----------
    n_preview : int
        ``Np``.
    gain_x : ndarray, shape (4,)
        ``K_x`` of the discrete design [N/m, N s/m, N/m, N s/m].
    velocity_gains : ndarray, shape (Np,)
        ``K_j`` on the previewed road velocities [N s/m].
    height_gains : ndarray, shape (Np,)
        ``H_i`` on the previewed heights at ``i V dt``, ``i = 1 .. Np`` [N/m].
    observation_gains : ndarray
        Gains on the observation's preview entries (interpolation and delay folded in)
        [N/m].
    preview_step_m : float
        ``V dt`` [m].
    speed_m_s : float
        The design speed ``V`` [m/s] (the env config's road speed).
    gain : ndarray, shape (1, 4)
        The continuous-time :class:`~controllers.lqr.ClippedLQR` gain of the same cost
        (for comparison; the law uses :attr:`gain_x`).
    """

    label = "lqr_preview"

    def __init__(self, preview_time_s: float = DEFAULT_PREVIEW_TIME_S,
                 comfort_weight: float | None = None,
                 road_holding_weight: float | None = None,
                 travel_weight: float | None = None, force_weight: float = 0.0,
                 mode: str = "oracle", name: str | None = None) -> None:
        self.preview_time_s = check_range("preview_time_s", preview_time_s, 0.0,
                                          MAX_PREVIEW_TIME_S, unit="s")
        super().__init__(comfort_weight, road_holding_weight, travel_weight, force_weight,
                         mode, name)
        self._given = self._w
        self.n_preview = 0
        self.gain_x = None
        self.velocity_gains = np.zeros(0)
        self.height_gains = np.zeros(0)
        self.observation_gains = np.zeros(0)
        self._prev_slice = slice(0, 0)
        self._p_obs = np.zeros(0)

    def _setup_force(self, env) -> None:
        from controllers.tune import load_tuned_gains

        tuned = load_tuned_gains().get("lqr", {})
        keys = ("comfort_weight", "road_holding_weight", "travel_weight")
        self._w = tuple(tuned.get(k) if g is None else g
                        for k, g in zip(keys, self._given, strict=True))
        super()._setup_force(env)
        cfg = env.config
        dt = float(env.dt)
        rw = cfg.reward
        cz, dz, w = lqr_cost_output(
            self.car, comfort_weight=self.weights["comfort"],
            comfort_ref_m_s2=rw.comfort_ref_m_s2,
            road_holding_weight=self.weights["road_holding"],
            travel_weight=self.weights["travel"], travel_ref_m=cfg.damper.bump_clearance_m,
            force_weight=self.force_weight,
            gas_stiffness_n_per_m=cfg.damper.gas_stiffness_n_per_m)
        cd = np.hstack([cz, dz])
        phi, gam, m_d = discretise_plant_and_cost(self.plant.A, self.plant.B,
                                                  cd.T @ w @ cd, dt)
        self.phi, self.gamma, self.m_d = phi, gam, m_d
        n_p = int(round(self.preview_time_s / dt))
        self.n_preview = n_p
        self.speed_m_s = v = float(cfg.road.speed_m_s)
        self.preview_step_m = v * dt
        self.gain_x, self.velocity_gains, self.riccati = preview_gains(
            phi, gam[:, 0], gam[:, 1], m_d, n_p)
        k_next = np.append(self.velocity_gains[1:], 0.0)
        self.height_gains = (self.velocity_gains - k_next) / dt
        s = cfg.sensors
        n_s = len(s.names)
        self._prev_slice = slice(n_s, n_s + len(s.preview_distances_m))
        self.observation_gains = np.zeros(len(s.preview_distances_m))
        if n_p == 0:
            return
        d = s.delay_steps
        need = (n_p + d) * self.preview_step_m
        dist = np.asarray(s.preview_distances_m, float)
        have = float(dist.max()) if dist.size else 0.0
        if have < need * (1.0 - 1e-9):
            late = (f" plus the sensors' delay of {d} periods (delay_steps)" if d else "")
            raise ValueError(
                f"{self.name}: a preview of {self.preview_time_s:g} s ({n_p} periods of "
                f"{dt * 1e3:g} ms){late} at {v:g} m/s needs road heights up to "
                f"{need:.4g} m ahead of the wheel, but sensors.preview_distances_m = "
                f"{list(s.preview_distances_m)} reaches {have:g} m: give "
                f"sensors.preview_distances_m reaching at least {need:.4g} m (heights are "
                f"interpolated linearly between the distances; distance 0 is implicit), "
                f"or a shorter preview_time_s")
        self.observation_gains = self.height_gains @ _interpolation_matrix(
            dist, self.preview_step_m * np.arange(d + 1, d + n_p + 1),
            self.preview_step_m * d)

    def measure(self, obs, info: Mapping[str, Any] | None) -> dict[str, float]:
        """The measurements of :attr:`needs` (as :class:`~controllers.lqr.ClippedLQR`),
        and the observation's preview entries (kept for :meth:`desired_force`).

        Parameters
        ----------
        obs : array_like
            The env's observation (its preview entries are read in both modes).
        info : mapping or None
            The env's info dict (the true states; required in ``oracle`` mode).

        Returns
        -------
        dict of str to float
            Measurement name -> value, in the units of
            :data:`~controllers.base.MEASUREMENTS`.
        """
        if self.n_preview:
            self._p_obs = np.asarray(obs, float)[self._prev_slice]
        return super().measure(obs, info)

    def desired_force(self, m: Mapping[str, float]) -> float:
        x = np.array([m["deflection"], m["body_velocity"], m["tyre_deflection"],
                      m["wheel_velocity"]])
        f = -float(self.gain_x @ x)
        if self.n_preview:
            f -= float(self.observation_gains @ self._p_obs)
        return f


def _interpolation_matrix(dist: np.ndarray, at: np.ndarray, ref: float) -> np.ndarray:
    """Matrix ``L`` with ``L p = p(at) - p(ref)``, ``p`` read at ``dist`` and ``p(0) = 0``,
    linear interpolation (``(len(at), len(dist))``)."""
    order = np.argsort(dist, kind="stable")
    xs = dist[order]
    keep = np.concatenate(([True], np.diff(xs) > 0.0))
    xs = xs[keep]
    zero = not (xs.size and xs[0] == 0.0)
    grid = np.concatenate(([0.0], xs)) if zero else xs
    out = np.zeros((at.size, dist.size))
    for col, k in enumerate(order[keep]):
        unit = np.zeros(grid.size)
        unit[col + (1 if zero else 0)] = 1.0
        out[:, k] = np.interp(at, grid, unit) - (np.interp(ref, grid, unit) if ref else 0.0)
    return out


__all__ = ["DEFAULT_PREVIEW_TIME_S", "MAX_PREVIEW_TIME_S", "PreviewLQR",
           "discretise_plant_and_cost", "preview_gains"]
