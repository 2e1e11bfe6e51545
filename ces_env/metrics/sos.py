"""Compiled second-order sections: the one loop that runs a digital filter sample by sample.

A digital weighting (:func:`ces_env.metrics.weighting.design_weighting`) is a cascade of
second-order sections. :func:`sos_step` runs one sample through the cascade in transposed
direct form II, the form of ``scipy.signal.sosfilt``; the streaming
:class:`ces_env.metrics.WeightingFilter` calls it from Python and the environment's
compiled shell (:mod:`ces_env.env.shell`) calls it for the Wk comfort filter of every car
and step, so both run the same arithmetic. :func:`sos_coefficients` turns scipy's
``(b0 b1 b2 a0 a1 a2)`` rows into the normalised ``(b0 b1 b2 a1 a2)`` that
:func:`sos_step` reads. Imports numpy and numba only.
"""

from __future__ import annotations

import numba
import numpy as np

from ces_env.metrics._arrays import FloatArray

__all__ = ["sos_coefficients", "sos_step"]


def sos_coefficients(sos: np.ndarray) -> FloatArray:
    """scipy ``sos`` rows (b0 b1 b2 a0 a1 a2) as normalised (b0 b1 b2 a1 a2).

    Parameters
    ----------
    sos : array_like, shape (K, 6)
        Second-order sections in the ``scipy.signal.sosfilt`` layout.

    Returns
    -------
    ndarray, shape (K, 5)
        Each row divided by its ``a0``, ``a0`` left out (C-contiguous).
    """
    sos = np.asarray(sos, float)
    return np.ascontiguousarray(np.column_stack((sos[:, :3] / sos[:, 3:4],
                                                 sos[:, 4:6] / sos[:, 3:4])))


@numba.njit(cache=True)
def sos_step(x: float, coef: FloatArray, c0: int, state: FloatArray, s0: int,
             n_sections: int) -> float:
    """One sample through ``n_sections`` second-order sections (transposed direct form II).

    Parameters
    ----------
    x : float
        Input sample [any unit].
    coef : ndarray
        Flat coefficients; section ``k`` is ``coef[c0 + 5k : c0 + 5k + 5]`` =
        ``(b0, b1, b2, a1, a2)`` (:func:`sos_coefficients`, raveled).
    c0 : int
        Offset of the first section in ``coef``.
    state : ndarray
        Flat filter state, two entries per section from ``s0``; updated in place.
    s0 : int
        Offset of the first section's state in ``state``.
    n_sections : int
        Number of sections K.

    Returns
    -------
    float
        Output sample [unit of ``x``].

    Notes
    -----
    Per section: ``y = b0 v + z1``, ``z1 = b1 v - a1 y + z2``, ``z2 = b2 v - a2 y``, the
    output ``y`` feeding the next section (``scipy.signal.sosfilt``).
    """
    v = x
    for k in range(n_sections):
        b = c0 + 5 * k
        z = s0 + 2 * k
        y = coef[b] * v + state[z]
        state[z] = coef[b + 1] * v - coef[b + 3] * y + state[z + 1]
        state[z + 1] = coef[b + 2] * v - coef[b + 4] * y
        v = y
    return v
