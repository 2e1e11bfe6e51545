"""State estimation for ``sensors`` mode: a Kalman filter designed with python-control.

A production CES car measures the body and wheel accelerations and the suspension
deflection (docs/model.md §11, :data:`ces_env.env.config.PRODUCTION_SENSORS`); the laws need the
body and wheel *velocities*.  :class:`QuarterCarKalmanFilter` estimates the full linear
quarter-car state from those three sensors.

Model (docs/model.md §4, :func:`ces_env.physics.car.quarter_car_matrices`), augmented with the
suspension force as a random-walk state::

    x = [z_s - z_u, z_s', z_u - z_r, z_u', F]            [m, m/s, m, m/s, N]
    x' = A x + G w,   w = [z_r', F']                      (white process noise)
    y  = [z_s'', z_u'', z_s - z_u] = C x + v              (white sensor noise)

``F`` is everything the suspension applies besides the main spring ``k_s (z_s - z_u)``:
damper (any current, any nonlinearity), gas spring and end stops.  Treating it as an
unknown input makes the filter independent of the valve model: the body accelerometer
and the deflection sensor then give ``F``; the two accelerometers give the dynamic tyre
force ``-(m_s z_s'' + m_u z_u'')`` and hence the tyre deflection, whose rate is the
wheel velocity less the road velocity.  The road velocity is the process noise that the
filter weighs against the sensor noise.

Noise intensities (all derived, none tuned on the test):

* road velocity: an ISO 8608 road with waviness 2 at speed V has a *white* road-velocity
  spectrum, one-sided ``G_v = 4 pi^2 Gd(n0) n0^2 V`` [std: docs/model.md §5], i.e. the
  two-sided intensity ``W_r = G_v / 2`` [m^2/s];
* suspension force: a random walk whose standard deviation reaches the full reachable
  force span ``dF`` of the valve (softest to hardest map force at 0.5 m/s) in one valve
  time constant ``tau`` (:attr:`ces_env.physics.reduction.ReducedValve.lag_time_constant_s`):
  ``W_F = dF^2 / tau`` [N^2/s] [est];
* sensors: the configured noise of :class:`ces_env.env.config.SensorConfig` plus
  quantisation ``q^2 / 12``, floored at :data:`SENSOR_NOISE_FLOOR` (an ideal sensor
  would make the Riccati equation singular).

The continuous model is discretised exactly (zero-order hold on the state, Van Loan for
the process-noise covariance), the stationary gain comes from ``control.dlqe`` and the
filter runs in its *filtered* (measurement-update) form, so the estimate at step k uses
the measurement of step k.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ces_env import roads
from ces_env.physics.car import QuarterCarParams, quarter_car_matrices
from controllers.inverse_map import InverseValveMap

#: Output names of :meth:`QuarterCarKalmanFilter.update` (units in the names' suffixes
#: follow :data:`ces_env.physics.car.LINEAR_STATES`).
ESTIMATE_NAMES = ("deflection", "body_velocity", "tyre_deflection", "wheel_velocity",
                  "suspension_force", "deflection_rate")

#: Sensors the filter reads, in the order of ``y``.
ESTIMATOR_SENSORS = ("body_acceleration", "wheel_acceleration", "deflection")

#: Standard deviation floor of each sensor's noise in the filter design [est: the
#: resolution of automotive MEMS accelerometers (+-5 g / +-50 g, 12-bit) and of a
#: ride-height sensor over its full stroke (10-bit over 0.25 m)], in m/s^2, m/s^2, m.
SENSOR_NOISE_FLOOR: dict[str, float] = {
    "body_acceleration": 0.02,
    "wheel_acceleration": 0.2,
    "deflection": 2.5e-4,
}


def road_velocity_intensity(gd_n0_m3: float, speed_m_s: float, n0_cycles_per_m: float = 0.1
                            ) -> float:
    """Two-sided white-noise intensity of the road vertical velocity [m^2/s].

    Parameters
    ----------
    gd_n0_m3 : float
        ISO 8608 displacement PSD at ``n0`` [m^3].
    speed_m_s : float
        Forward speed [m/s].
    n0_cycles_per_m : float
        Reference spatial frequency [1/m], 0.1 cycles/m [std: ISO 8608].

    Returns
    -------
    float
        ``W = 2 pi^2 Gd(n0) n0^2 V``: half the one-sided velocity PSD
        ``4 pi^2 Gd(n0) n0^2 V`` of a waviness-2 road (docs/model.md §5).
    """
    return float(2.0 * np.pi**2 * gd_n0_m3 * n0_cycles_per_m**2 * speed_m_s)


def augmented_model(car: QuarterCarParams, extra_stiffness_n_per_m: float = 0.0):
    """Continuous matrices of the force-augmented quarter car (module docstring).

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    extra_stiffness_n_per_m : float
        Stiffness in parallel with the main spring that is *not* left to ``F`` [N/m];
        default 0 (the gas spring is part of ``F``).

    Returns
    -------
    a : ndarray, shape (5, 5)
    g : ndarray, shape (5, 2)
        Process-noise input matrix for ``w = [z_r', F']``.
    c : ndarray, shape (3, 5)
        Outputs ``[z_s'', z_u'', z_s - z_u]``.
    """
    a4, b4, c4, _ = quarter_car_matrices(car, 0.0, extra_stiffness_n_per_m)
    a = np.zeros((5, 5))
    a[:4, :4] = a4
    a[:4, 4] = b4[:, 1]  # the force enters like the actuator force
    g = np.zeros((5, 2))
    g[:4, 0] = b4[:, 0]
    g[4, 1] = 1.0
    c = np.zeros((3, 5))
    c[0] = a[1]
    c[1] = a[3]
    c[2, 0] = 1.0
    # Tyre damping makes z_u'' depend on the road velocity (a noise feed-through); the
    # filter neglects it (c_t = 0 in the benchmark car).
    del c4
    return a, g, c


def _van_loan(a: np.ndarray, g: np.ndarray, w: np.ndarray, dt: float):
    """Exact zero-order-hold discretisation of ``x' = A x + G w`` [Van Loan 1978]."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = g @ w @ g.T
    m[n:, n:] = a.T
    f = expm(m * dt)
    ad = f[n:, n:].T
    qd = ad @ f[:n, n:]
    return ad, 0.5 * (qd + qd.T)


@dataclass
class KalmanDesign:
    """The matrices of a designed filter (for inspection and tests).

    Attributes
    ----------
    ad, c : ndarray
        Discrete state transition (5, 5) and output (3, 5) matrices.
    qd, r : ndarray
        Discrete process (5, 5) and sensor (3, 3) noise covariances.
    gain : ndarray, shape (5, 3)
        Measurement-update gain ``M = P C^T (C P C^T + R)^-1``.
    predictor_gain : ndarray, shape (5, 3)
        ``L`` as returned by ``control.dlqe`` (``L = A_d M``).
    prior_covariance : ndarray, shape (5, 5)
        Stationary prior covariance ``P`` (``control.dlqe``).
    """

    ad: np.ndarray
    c: np.ndarray
    qd: np.ndarray
    r: np.ndarray
    gain: np.ndarray
    predictor_gain: np.ndarray
    prior_covariance: np.ndarray


def design_kalman(car: QuarterCarParams, dt_s: float, *, road_intensity_m2_s: float,
                  force_intensity_n2_s: float, sensor_std: Mapping[str, float]) -> KalmanDesign:
    """Stationary Kalman filter of the force-augmented quarter car with ``control.dlqe``.

    Parameters
    ----------
    car : QuarterCarParams
        The car.
    dt_s : float
        Sample period [s].
    road_intensity_m2_s : float
        Road-velocity white-noise intensity [m^2/s] (:func:`road_velocity_intensity`).
    force_intensity_n2_s : float
        Suspension-force random-walk intensity [N^2/s].
    sensor_std : mapping
        Noise standard deviation of each of :data:`ESTIMATOR_SENSORS` (m/s^2, m/s^2, m).

    Returns
    -------
    KalmanDesign
    """
    import control

    a, g, c = augmented_model(car)
    w = np.diag([road_intensity_m2_s, force_intensity_n2_s])
    ad, qd = _van_loan(a, g, w, dt_s)
    r = np.diag([sensor_std[n] ** 2 for n in ESTIMATOR_SENSORS])
    # dlqe(A, G, C, QN, RN) with G = I and QN the discrete process covariance.
    lp, p, _ = control.dlqe(ad, np.eye(5), c, qd, r)
    p = np.asarray(p)
    s = c @ p @ c.T + r
    m = np.linalg.solve(s, c @ p).T
    return KalmanDesign(ad=ad, c=c, qd=qd, r=r, gain=m, predictor_gain=np.asarray(lp),
                        prior_covariance=p)


class QuarterCarKalmanFilter:
    """Stationary Kalman filter from body/wheel accelerometers and deflection.

    Parameters
    ----------
    car : QuarterCarParams
        The car the filter models.
    dt_s : float
        Sample period [s] (the env's control period).
    gd_n0_m3 : float
        ISO 8608 Gd(n0) of the design road [m^3]; default class C (256e-6).
    speed_m_s : float
        Design speed [m/s]; default 20.
    force_span_n : float
        Reachable damper-force span ``dF`` [N] (module docstring); default 4000 N
        [est: docs/model.md §2.6, softest 200-400 N to hardest 3000-4000 N at 0.5 m/s], normally
        given by :meth:`from_env` from the valve map.
    valve_time_constant_s : float
        Valve time constant ``tau`` [s]; default 8.2 ms (the default valve's t63).
    sensor_std : mapping, optional
        Sensor noise standard deviations; missing ones take :data:`SENSOR_NOISE_FLOOR`.

    Notes
    -----
    With the stationary gain ``M`` the update per sample is::

        x- = A_d x+                 (prediction)
        x+ = x- + M (y - C x-)      (measurement update)
    """

    def __init__(self, car: QuarterCarParams, dt_s: float, *, gd_n0_m3: float = 256e-6,
                 speed_m_s: float = 20.0, force_span_n: float = 4000.0,
                 valve_time_constant_s: float = 8.2e-3,
                 sensor_std: Mapping[str, float] | None = None) -> None:
        if not (dt_s > 0 and gd_n0_m3 > 0 and speed_m_s > 0 and force_span_n > 0
                and valve_time_constant_s > 0):
            raise ValueError("dt_s, gd_n0_m3, speed_m_s, force_span_n and "
                             "valve_time_constant_s must all be > 0")
        std = dict(SENSOR_NOISE_FLOOR)
        for k, v in (sensor_std or {}).items():
            if k not in std:
                raise ValueError(f"sensor_std names {k!r}, not one of {ESTIMATOR_SENSORS}")
            std[k] = max(float(v), SENSOR_NOISE_FLOOR[k])
        self.car = car
        self.dt_s = float(dt_s)
        self.sensor_std = std
        self.design = design_kalman(
            car, dt_s, road_intensity_m2_s=road_velocity_intensity(gd_n0_m3, speed_m_s),
            force_intensity_n2_s=force_span_n**2 / valve_time_constant_s, sensor_std=std)
        self._x = np.zeros(5)

    @classmethod
    def from_env(cls, env, *, gd_n0_m3: float | None = None,
                 speed_m_s: float | None = None) -> QuarterCarKalmanFilter:
        """A filter for an environment: its car, period, road, sensors and valve map.

        Parameters
        ----------
        env : gymnasium.Env
            A ``ces_env`` environment (wrapped or not).
        gd_n0_m3 : float, optional
            Design road: ISO 8608 displacement PSD at ``n0`` [m^3]; default the env's
            configured road (class C if the configured road is not ISO 8608).
        speed_m_s : float, optional
            Design speed [m/s]; default the env's configured road speed.

        Returns
        -------
        QuarterCarKalmanFilter
        """
        u = env.unwrapped
        cfg = u.config
        road = cfg.road
        if gd_n0_m3 is None:
            gd_n0_m3 = road.gd_n0_m3 or roads.ISO8608_GD_N0_M3[road.road_class]
        speed = road.speed_m_s if speed_m_s is None else speed_m_s
        imap = InverseValveMap.from_env(env)
        s = cfg.sensors
        std = {}
        for n in ESTIMATOR_SENSORS:
            q = s.quantisation.get(n, 0.0)
            std[n] = float(np.hypot(s.noise_std.get(n, 0.0), q / np.sqrt(12.0)))
        return cls(cfg.car_params, cfg.control_period_s, gd_n0_m3=gd_n0_m3,
                   speed_m_s=speed, force_span_n=imap.force_span_n,
                   valve_time_constant_s=imap.lag_time_constant_s, sensor_std=std)

    def reset(self, deflection_m: float = 0.0) -> None:
        """Start from the static equilibrium (the env's starting state).

        Parameters
        ----------
        deflection_m : float
            Initial deflection [m] (normally 0).
        """
        self._x = np.zeros(5)
        self._x[0] = deflection_m

    def update(self, body_acceleration_m_s2: float, wheel_acceleration_m_s2: float,
               deflection_m: float) -> dict[str, float]:
        """Advance one sample and return the estimate.

        Parameters
        ----------
        body_acceleration_m_s2, wheel_acceleration_m_s2 : float
            Measured accelerations [m/s^2] (deviation from static: gravity removed).
        deflection_m : float
            Measured deflection, positive in extension [m].

        Returns
        -------
        dict
            :data:`ESTIMATE_NAMES`: deflection [m], body_velocity [m/s], tyre_deflection
            [m], wheel_velocity [m/s], suspension_force [N] and deflection_rate [m/s].
        """
        d = self.design
        xm = d.ad @ self._x
        y = np.array([body_acceleration_m_s2, wheel_acceleration_m_s2, deflection_m])
        x = xm + d.gain @ (y - d.c @ xm)
        self._x = x
        return self.estimate

    @property
    def estimate(self) -> dict[str, float]:
        """The current estimate (see :meth:`update`)."""
        x = self._x
        return {"deflection": float(x[0]), "body_velocity": float(x[1]),
                "tyre_deflection": float(x[2]), "wheel_velocity": float(x[3]),
                "suspension_force": float(x[4]), "deflection_rate": float(x[1] - x[3])}

    @property
    def state(self) -> np.ndarray:
        """A copy of the augmented state ``[z_s - z_u, z_s', z_u - z_r, z_u', F]``."""
        return self._x.copy()
