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

#: Layout of the estimator state ``st`` of one car.
ST_PREV_DEFL, ST_RATE_EST, ST_HAS_PREV = range(3)
N_ST = 3
#: Layout of ``terms``: weighted acceleration, the five reward terms, their sum.
T_AW, T_COMFORT, T_ROAD, T_TRAVEL, T_STOP, T_EFFORT, T_TOTAL = range(7)
N_TERMS = 7
#: Header of the integer buffer ``ibuf`` (the sensor sources follow it).
(IB_ROW, IB_NSOS, IB_NOBS, IB_RATE_POS, IB_AS, IB_FTDYN, IB_DEFL, IB_CUR,
 IB_STOP_MASK) = range(9)
N_IB = 9
#: Header of the float buffer ``fbuf`` (then weights 5, sos 5K, zi 2K, st, low, high, terms).
FB_ALPHA, FB_DT = range(2)
N_FB = 2


class ShellBuffers:
    """The two buffers of :func:`shell_step` and named views into them.

    Parameters
    ----------
    row : int
        The car's row in the system outputs.
    sos : ndarray (K, 5)
        Wk sections (b0, b1, b2, a1, a2), :func:`sos_coefficients`.
    weights : sequence of 5 floats
        Comfort, road-holding, travel, end-stop, effort weights over their references.
    src, low, high : sequences
        Per observation entry: output column (or -1) and saturation range.
    rate_pos, columns, stop_mask, alpha, dt
        See :func:`shell_step`.
    """

    def __init__(self, row, sos, weights, src, low, high, rate_pos, columns, stop_mask,
                 alpha, dt) -> None:
        k = sos.shape[0]
        m = len(src)
        self.ibuf = np.array([row, k, m, rate_pos, *columns, stop_mask, *src], np.int64)
        parts = [np.array([alpha, dt]), np.asarray(weights, float), sos.ravel(),
                 np.zeros(2 * k), np.zeros(N_ST), np.asarray(low, float),
                 np.asarray(high, float), np.zeros(N_TERMS)]
        self._offs = [int(x) for x in np.cumsum([0] + [x.size for x in parts])]
        self.fbuf = np.concatenate(parts)
        self._views()

    def _views(self) -> None:
        o = self._offs
        self.zi = self.fbuf[o[3]:o[4]]
        self.st = self.fbuf[o[4]:o[5]]
        self.terms = self.fbuf[o[7]:o[8]]

    def __getstate__(self) -> dict:
        return {"ibuf": self.ibuf, "fbuf": self.fbuf, "_offs": self._offs}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._views()  # views do not survive pickling as views


@numba.njit(cache=True)
def shell_step(out, ev, fbuf, ibuf, obs):
    """Comfort filter, reward terms and (ideal-sensor) observation of one car.

    Parameters
    ----------
    out : ndarray (N, N_OUT)
        System outputs (:data:`ces_env.system.OUTPUT_NAMES`); row ``ibuf[IB_ROW]``.
    ev : int
        Event bits of the period; ``ev & stop_mask`` means an end stop was in contact.
    fbuf, ibuf : ndarray
        :class:`ShellBuffers`: the filter coefficient ``alpha = exp(-2 pi f_c dt)`` of
        the deflection-rate estimator, the period ``dt`` [s], the reward weights (over the
        squares of their references), the Wk sections ``(b0, b1, b2, a1, a2)`` and their
        state (transposed direct form II, as ``scipy.signal.sosfilt``), the estimator
        state, the sensor ranges and the output ``terms`` (``a_w`` [m/s^2], the five
        reward terms and their sum); the car's row, the output columns used and each
        observation entry's source column (-1: filled here for the rate estimate at
        ``rate_pos``, else by the caller).
    obs : ndarray float32
        Observation, written.
    """
    j = ibuf[IB_ROW]
    k_sos = ibuf[IB_NSOS]
    m = ibuf[IB_NOBS]
    rate_pos = ibuf[IB_RATE_POS]
    alpha = fbuf[FB_ALPHA]
    dt = fbuf[FB_DT]
    o_w = N_FB
    o_sos = o_w + 5
    o_zi = o_sos + 5 * k_sos
    o_st = o_zi + 2 * k_sos
    o_low = o_st + N_ST
    o_high = o_low + m
    o_t = o_high + m
    v = out[j, ibuf[IB_AS]]
    for k in range(k_sos):
        b = o_sos + 5 * k
        z = o_zi + 2 * k
        y = fbuf[b] * v + fbuf[z]
        fbuf[z] = fbuf[b + 1] * v - fbuf[b + 3] * y + fbuf[z + 1]
        fbuf[z + 1] = fbuf[b + 2] * v - fbuf[b + 4] * y
        v = y
    fbuf[o_t + T_AW] = v
    c_comfort = -fbuf[o_w] * v * v
    f = out[j, ibuf[IB_FTDYN]]
    c_road = -fbuf[o_w + 1] * f * f
    # Travel: -w_t (d / bump_clearance)^2 (the clearance is folded into the weight), d the
    # deflection from the static ride height, not from the episode's mean: the end stops
    # are fixed relative to the static height, a step cannot know the mean, and pack-down
    # (a mean d < 0) uses up working space and must cost (env docstring, Rewards).
    d = out[j, ibuf[IB_DEFL]]
    c_travel = -fbuf[o_w + 2] * d * d
    c_stop = -fbuf[o_w + 3] if (ev & ibuf[IB_STOP_MASK]) != 0 else 0.0
    c = out[j, ibuf[IB_CUR]]
    c_effort = -fbuf[o_w + 4] * c * c
    fbuf[o_t + T_COMFORT] = c_comfort
    fbuf[o_t + T_ROAD] = c_road
    fbuf[o_t + T_TRAVEL] = c_travel
    fbuf[o_t + T_STOP] = c_stop
    fbuf[o_t + T_EFFORT] = c_effort
    fbuf[o_t + T_TOTAL] = c_comfort + c_road + c_travel + c_stop + c_effort
    if rate_pos >= 0:
        if fbuf[o_st + ST_HAS_PREV] != 0.0:
            raw = (d - fbuf[o_st + ST_PREV_DEFL]) / dt
            fbuf[o_st + ST_RATE_EST] = (alpha * fbuf[o_st + ST_RATE_EST]
                                        + (1.0 - alpha) * raw)
        fbuf[o_st + ST_PREV_DEFL] = d
        fbuf[o_st + ST_HAS_PREV] = 1.0
    for k in range(m):
        src = ibuf[N_IB + k]
        if src >= 0:
            x = out[j, src]
        elif k == rate_pos:
            x = fbuf[o_st + ST_RATE_EST]
        else:
            continue
        obs[k] = min(max(x, fbuf[o_low + k]), fbuf[o_high + k])


def sos_coefficients(sos: np.ndarray) -> np.ndarray:
    """scipy ``sos`` rows (b0 b1 b2 a0 a1 a2) as normalised (b0 b1 b2 a1 a2)."""
    sos = np.asarray(sos, float)
    return np.ascontiguousarray(np.column_stack((sos[:, :3] / sos[:, 3:4],
                                                 sos[:, 4:6] / sos[:, 3:4])))
