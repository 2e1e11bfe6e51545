"""Compiled arithmetic of the environment shell: comfort filter, reward terms, sensors.

Not physics: what the environment makes of the system outputs each control period.  It
is compiled because at a 1 ms control period the Python arithmetic of the observation,
the Wk filter and five reward terms costs as much as a Pendulum-v1 step; one call does
it all.  The Python reference of each piece is in :mod:`ces_env.env` (sensor
imperfections) and :class:`ces_env.metrics.WeightingFilter` (a test checks they agree).
"""

from __future__ import annotations

import numba
import numpy as np

#: Layout of the float state vector ``st`` of one car.
ST_PREV_DEFL, ST_RATE_EST, ST_HAS_PREV = range(3)
N_ST = 3
#: Layout of ``terms``: weighted acceleration, the five reward terms, their sum.
T_AW, T_COMFORT, T_ROAD, T_TRAVEL, T_STOP, T_EFFORT, T_TOTAL = range(7)
N_TERMS = 7


@numba.njit(cache=True)
def shell_step(out, ev, stop_mask, i_as, i_ftdyn, i_defl, i_cur, weights, sos, zi, st,
               src, low, high, rate_pos, alpha, dt, obs, terms):
    """Comfort filter, reward terms and (ideal-sensor) observation of one car.

    Parameters
    ----------
    out : ndarray
        The car's row of system outputs (:data:`ces_env.system.OUTPUT_NAMES`).
    ev : int
        Event bits of the period; ``ev & stop_mask`` means an end stop was in contact.
    i_as, i_ftdyn, i_defl, i_cur : int
        Columns of body acceleration, dynamic tyre force, deflection, current in ``out``.
    weights : ndarray (5,)
        Comfort, road-holding, travel, end-stop and effort weights, already divided by
        the squares of their references.
    sos, zi : ndarray
        Wk filter sections ``(b0, b1, b2, a1, a2)`` and their state (transposed direct
        form II, as ``scipy.signal.sosfilt``).
    st : ndarray (N_ST,)
        Deflection-rate estimator state.
    src, low, high : ndarray
        Output column, lower and upper range of each sensor; ``src[k] < 0`` leaves
        ``obs[k]`` alone (filled by the caller).
    rate_pos : int
        Position of ``deflection_rate_estimate`` in the observation, or -1.
    alpha, dt : float
        Estimator filter coefficient ``exp(-2 pi f_c dt)`` and period [s].
    obs : ndarray float32
        Observation, written.
    terms : ndarray (N_TERMS,)
        Written: ``a_w`` [m/s^2], the reward terms and their sum.
    """
    v = out[i_as]
    for k in range(sos.shape[0]):
        y = sos[k, 0] * v + zi[k, 0]
        zi[k, 0] = sos[k, 1] * v - sos[k, 3] * y + zi[k, 1]
        zi[k, 1] = sos[k, 2] * v - sos[k, 4] * y
        v = y
    terms[T_AW] = v
    terms[T_COMFORT] = -weights[0] * v * v
    f = out[i_ftdyn]
    terms[T_ROAD] = -weights[1] * f * f
    d = out[i_defl]
    terms[T_TRAVEL] = -weights[2] * d * d
    terms[T_STOP] = -weights[3] if (ev & stop_mask) != 0 else 0.0
    c = out[i_cur]
    terms[T_EFFORT] = -weights[4] * c * c
    terms[T_TOTAL] = (terms[T_COMFORT] + terms[T_ROAD] + terms[T_TRAVEL] + terms[T_STOP]
                      + terms[T_EFFORT])
    if rate_pos >= 0:
        if st[ST_HAS_PREV] != 0.0:
            raw = (d - st[ST_PREV_DEFL]) / dt
            st[ST_RATE_EST] = alpha * st[ST_RATE_EST] + (1.0 - alpha) * raw
        st[ST_PREV_DEFL] = d
        st[ST_HAS_PREV] = 1.0
    for k in range(src.shape[0]):
        if src[k] >= 0:
            x = out[src[k]]
        elif k == rate_pos:
            x = st[ST_RATE_EST]
        else:
            continue
        obs[k] = min(max(x, low[k]), high[k])


def sos_coefficients(sos: np.ndarray) -> np.ndarray:
    """scipy ``sos`` rows (b0 b1 b2 a0 a1 a2) as normalised (b0 b1 b2 a1 a2)."""
    sos = np.asarray(sos, float)
    return np.ascontiguousarray(np.column_stack((sos[:, :3] / sos[:, 3:4],
                                                 sos[:, 4:6] / sos[:, 3:4])))
