"""Compiled stiff integration shared by every model of the package.

The valve volumes have time constants of tens of microseconds while the car lives at
1-15 Hz, so the coupled system is stiff.  This module provides one L-stable, linearly
implicit Rosenbrock method (ROS2 of Verwer et al., 1999), compiled with numba and written
once for any right-hand side: the valve alone (flow bench), the damper and the quarter car
all call :func:`ros2_advance` with their own ``rhs``.

The right-hand side is any ``@numba.njit`` function with the signature
``rhs(t, y, args, dydt) -> None`` (``args`` is a tuple of arrays and scalars that the rhs
unpacks, ``dydt`` is written in place).  A ``project(y, args) -> int`` function is applied
after each accepted substep (used to clamp pressures at the saturation pressure and flag
cavitation) and returns a bit mask of events that happened.

:func:`ros2_advance` and :func:`ros2_advance_ws` are compiled ``inline="always"``: each
model writes a small cached kernel that calls them with its own global ``rhs`` and
``project``.  A cached numba function
must not take functions as *arguments*: its on-disk index would hold references to
dispatchers of a past process, and saving a new signature then fails with
"underlying object has vanished".

Method (Verwer, Spee, Blom, Hundsdorfer, SIAM J. Sci. Comput. 20(4), 1999, eq. 2.3)::

    W = I - gamma h J,  gamma = 1 + 1/sqrt(2)
    W k1 = f(t, y_n)
    W k2 = f(t + h, y_n + h k1) - 2 k1
    y_{n+1} = y_n + 3/2 h k1 + 1/2 h k2

ROS2 is second order for *any* matrix J (it is a W-method), and L-stable when J is the
exact Jacobian.  That is why the Jacobian may be refreshed only every few substeps, and
why an explicit time dependence of f (inputs interpolated in time) keeps second order
without a df/dt term.  The embedded first-order solution ``y_n + h k1`` gives the local
error estimate ``h/2 (k1 + k2)`` used by the adaptive step control.

The Jacobian is formed by one-sided finite differences, with a per-component scale so that
pressures (1e6 Pa) and lifts (1e-4 m) are perturbed alike.  The tiny dense LU with partial
pivoting is written here because numpy's ``linalg.solve`` allocates on every call and
dominates the cost for 8-14 states; scipy cannot be called from compiled code.
"""

from __future__ import annotations

import math

import numba
import numpy as np

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)

#: Status codes returned by :func:`ros2_advance`.
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_TOO_SMALL = 2


@numba.njit(cache=True)
def _lu_factor(a: np.ndarray, piv: np.ndarray) -> bool:
    """In-place LU factorisation with partial pivoting; False if singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        amax = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > amax:
                amax = abs(a[i, k])
                p = i
        piv[k] = p
        if amax == 0.0 or not math.isfinite(amax):
            return False
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
            f = a[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
    return True


@numba.njit(cache=True)
def _lu_solve(a: np.ndarray, piv: np.ndarray, b: np.ndarray) -> None:
    """Solve ``A x = b`` in place with the factors of :func:`_lu_factor`."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(1, n):
        s = b[i]
        for j in range(i):
            s -= a[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]


@numba.njit(inline="always")
def _jacobian(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp) -> None:
    """Forward-difference Jacobian ``jac[i, j] = d f_i / d y_j``."""
    n = y.shape[0]
    for j in range(n):
        ytmp[j] = y[j]
    for j in range(n):
        dy = 1.0e-7 * max(abs(y[j]), yscale[j])
        ytmp[j] = y[j] + dy
        rhs(t, ytmp, args, ftmp)
        inv = 1.0 / dy
        for i in range(n):
            jac[i, j] = (ftmp[i] - f0[i]) * inv
        ytmp[j] = y[j]


@numba.njit(cache=True)
def _all_finite(v: np.ndarray) -> bool:
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


#: Layout of the float workspace of :func:`ros2_advance_ws` (see :func:`ros2_workspace`).
WS_H_NEXT = 0  # substep size to try first in the next call (0: start from h_max)
WS_JAC_AGE = 1  # accepted substeps since the stored Jacobian was formed (>= max: stale)
WS_H_LU = 2  # substep size of the stored LU factors of W (0: none)
WS_HEADER = 3
#: Step-size hysteresis of :func:`ros2_advance_ws`: a proposed growth up to this factor
#: keeps the step (and so the LU factors of W) unchanged.
HOLD_FACTOR = 1.2


def ros2_workspace(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A fresh workspace for :func:`ros2_advance_ws` on ``n`` states: ``(work, iwork)``.

    ``work`` (float64) holds the step size carried from call to call, the Jacobian's age,
    the Jacobian, the LU factors of ``W = I - gamma h J`` and scratch vectors; ``iwork``
    (int64) the pivots.  A fresh workspace makes the next call behave exactly like
    :func:`ros2_advance` (a Jacobian at the start, the first substep ``min(h_max,
    duration)``).  Keep one workspace per independent trajectory.
    """
    work = np.zeros(WS_HEADER + 2 * n * n + 8 * n)
    work[WS_JAC_AGE] = 1.0e18
    return work, np.zeros(n, dtype=np.int64)


@numba.njit(inline="always")
def ros2_advance(rhs, project, t0, y, duration, h_max, args, yscale, atol, rtol, jac_max_age,
                 stats):
    """Advance ``y`` in place from ``t0`` over ``duration`` with adaptive ROS2 substeps.

    Parameters
    ----------
    rhs, project : numba functions
        ``rhs(t, y, args, dydt)`` and ``project(y, args) -> int`` (see module docstring).
    t0 : float
        Start time [s].
    y : ndarray
        State, overwritten with the state at ``t0 + duration``.
    duration : float
        Length of the interval [s] (one control period).
    h_max : float
        Largest substep [s]; the interval is started with ``min(h_max, duration)``.
    args : tuple
        Passed through to ``rhs`` and ``project``.
    yscale : ndarray
        Typical magnitude of each state (for the error norm and the Jacobian increments).
    atol, rtol : float
        Error tolerance: a substep is accepted when
        ``max_i |err_i| / (atol * yscale_i + rtol * |y_i|) <= 1``.
    jac_max_age : int
        The Jacobian is formed at the start of the interval, after every rejected substep
        and after ``jac_max_age`` accepted substeps (1 = every substep).  Reuse is sound
        because ROS2 keeps its order for any J; rejection triggers a fresh J, which keeps
        the method's stability where the dynamics change fast (a poppet hitting a seat).
    stats : ndarray of int64, shape (4,)
        Incremented in place: accepted substeps, rejected substeps, Jacobians, event mask
        (bitwise OR of the ``project`` results).

    Returns
    -------
    status : int
        ``STATUS_OK``, ``STATUS_NONFINITE`` (the state became NaN or inf; ``y`` holds the
        last finite state) or ``STATUS_STEP_TOO_SMALL``.
    t_fail : float
        Time reached [s] (``t0 + duration`` on success).
    """
    n = y.shape[0]
    work = np.zeros(WS_HEADER + 2 * n * n + 8 * n)
    work[WS_JAC_AGE] = 1.0e18
    iwork = np.zeros(n, dtype=np.int64)
    return ros2_advance_ws(rhs, project, None, t0, y, duration, h_max, args, yscale,
                           atol, rtol, jac_max_age, stats, work, iwork)


@numba.njit(inline="always")
def ros2_advance_ws(rhs, project, jacobian, t0, y, duration, h_max, args, yscale, atol, rtol,
                    jac_max_age, stats, work, iwork):
    """:func:`ros2_advance` with a persistent workspace and a pluggable Jacobian.

    Same method, arguments, error control and return values as :func:`ros2_advance`, plus

    jacobian : numba function or None
        ``jacobian(t, y, args, jac)`` writes ``jac[i, j] = d f_i / d y_j`` at ``(t, y)``
        (an analytic Jacobian of ``rhs``, same ``args``).  None selects the generic
        forward differences of :func:`_jacobian` (one ``rhs`` per state).
    work, iwork : ndarray
        From :func:`ros2_workspace`, kept by the caller between consecutive calls on the
        same trajectory.  They carry over (i) the step size that the error control
        proposed at the end of the previous call, so that an interval does not start with
        a too-large substep that gets rejected, (ii) the Jacobian and its age, so that a
        Jacobian is formed only every ``jac_max_age`` accepted substeps and after a
        rejection, not at every interval start, and (iii) the LU factors of W, reused
        while neither h nor J changed.  ROS2 is a W-method: any J keeps its second order,
        and a rejection still refreshes J where the dynamics change fast.
    """
    n = y.shape[0]
    o = WS_HEADER
    jac = work[o:o + n * n].reshape((n, n))
    o += n * n
    w = work[o:o + n * n].reshape((n, n))
    o += n * n
    f0 = work[o:o + n]
    k1 = work[o + n:o + 2 * n]
    k2 = work[o + 2 * n:o + 3 * n]
    ytmp = work[o + 3 * n:o + 4 * n]
    ftmp = work[o + 4 * n:o + 5 * n]
    ynew = work[o + 5 * n:o + 6 * n]
    piv = iwork
    t = t0
    t_end = t0 + duration
    h = work[WS_H_NEXT]
    h = min(h_max, duration) if h <= 0.0 else min(h, h_max)
    h_lu = work[WS_H_LU]
    h_min = 1.0e-12 + 1.0e-9 * duration
    jac_age = work[WS_JAC_AGE]
    while t < t_end - 1.0e-15 * (1.0 + abs(t_end)):
        h_free = h  # the controller's proposal before it is cut to hit t_end
        cut = t + h > t_end
        if cut:
            h = t_end - t
        rhs(t, y, args, f0)
        if not _all_finite(f0):
            work[WS_H_LU] = 0.0
            return STATUS_NONFINITE, t
        if jac_age >= jac_max_age:
            if jacobian is None:
                _jacobian(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp)
            else:
                jacobian(t, y, args, jac)
            stats[2] += 1
            jac_age = 0
            h_lu = 0.0
        accepted = False
        while not accepted:
            if h != h_lu:
                for i in range(n):
                    for j in range(n):
                        w[i, j] = -GAMMA * h * jac[i, j]
                    w[i, i] += 1.0
                if not _lu_factor(w, piv):
                    work[WS_H_LU] = 0.0
                    return STATUS_NONFINITE, t
                h_lu = h
            for i in range(n):
                k1[i] = f0[i]
            _lu_solve(w, piv, k1)
            for i in range(n):
                ytmp[i] = y[i] + h * k1[i]
            rhs(t + h, ytmp, args, ftmp)
            for i in range(n):
                k2[i] = ftmp[i] - 2.0 * k1[i]
            _lu_solve(w, piv, k2)
            err = 0.0
            for i in range(n):
                ynew[i] = y[i] + 1.5 * h * k1[i] + 0.5 * h * k2[i]
                e = abs(0.5 * h * (k1[i] + k2[i])) / (atol * yscale[i] + rtol * abs(ynew[i]))
                if e > err:
                    err = e
            if not math.isfinite(err):
                err = 1.0e10
            if err <= 1.0:
                accepted = True
                if not _all_finite(ynew):
                    work[WS_H_LU] = 0.0
                    return STATUS_NONFINITE, t
                for i in range(n):
                    y[i] = ynew[i]
                t += h
                stats[0] += 1
                jac_age += 1
                stats[3] |= project(y, args)
                # second-order controller, safety 0.8, growth at most 2x
                fac = 0.8 / math.sqrt(max(err, 1.0e-4))
                if 1.0 <= fac <= HOLD_FACTOR:
                    fac = 1.0  # hold h: the LU factors of W stay valid
                h_new = min(h_max, h * min(2.0, fac))
                if cut and fac >= 1.0 and h_new < h_free:
                    h_new = h_free  # a step cut short to hit t_end says nothing new
                h = h_new
            else:
                stats[1] += 1
                cut = False
                h = h * max(0.2, 0.8 / math.sqrt(err))
                if h < h_min:
                    work[WS_H_LU] = 0.0
                    return STATUS_STEP_TOO_SMALL, t
                if jac_age > 0:  # retry with a Jacobian at this very point
                    if jacobian is None:
                        _jacobian(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp)
                    else:
                        jacobian(t, y, args, jac)
                    stats[2] += 1
                    jac_age = 0
                    h_lu = 0.0
    work[WS_H_NEXT] = h
    work[WS_JAC_AGE] = jac_age
    work[WS_H_LU] = h_lu
    return STATUS_OK, t


def compiled_entry(dispatcher, args: tuple):
    """The compiled entry of a numba ``dispatcher`` for exactly these argument types.

    Calling a dispatcher from Python resolves the type of every argument (about 0.15 us
    each, several us for a kernel with twenty arguments); the compiled overload's entry
    point skips that.  Later calls must pass arguments of the same types (the callers
    own their arrays: float64, C-contiguous).  Falls back to the dispatcher when no
    overload matches (call it once first so that one exists).
    """
    sig = tuple(numba.typeof(a) for a in args)
    cres = dispatcher.overloads.get(sig)
    return dispatcher if cres is None else cres.entry_point


class IntegrationError(RuntimeError):
    """Raised when the integrator diverges; carries the time and the last state.

    Attributes
    ----------
    time_s : float
        Simulation time at which the failure was detected [s].
    state : numpy.ndarray
        The last finite state (a copy).
    state_names : tuple of str
        Names of the state components, when the caller knows them.
    """

    def __init__(self, message: str, time_s: float, state: np.ndarray,
                 state_names: tuple[str, ...] = ()) -> None:
        self.time_s = float(time_s)
        self.state = np.array(state, dtype=float, copy=True)
        self.state_names = tuple(state_names)
        if state_names:
            pairs = ", ".join(f"{k}={v:.6g}" for k, v in zip(state_names, self.state, strict=False))
        else:
            pairs = np.array2string(self.state, precision=6)
        super().__init__(f"{message} at t={self.time_s:.6g} s; state: {pairs}")


def check_status(status: int, t_fail: float, y: np.ndarray,
                 state_names: tuple[str, ...] = ()) -> None:
    """Raise :class:`IntegrationError` for a non-OK status of :func:`ros2_advance`."""
    if status == STATUS_OK:
        return
    reason = {
        STATUS_NONFINITE: "integrator diverged (non-finite state or derivative)",
        STATUS_STEP_TOO_SMALL: "integrator step size fell below its minimum",
    }.get(int(status), f"integrator failed with status {status}")
    raise IntegrationError(reason, t_fail, y, state_names)
