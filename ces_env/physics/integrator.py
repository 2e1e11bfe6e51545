"""Compiled stiff integration shared by every model of the package.

The valve volumes have time constants of tens of microseconds while the car lives at
1-15 Hz, so the coupled system is stiff.  This module provides two L-stable, linearly
implicit Rosenbrock W-methods, compiled with numba and written once for any right-hand
side: ROS2 of Verwer et al. (1999), below, and the third-order ROS34PW2 of Rang and
Angermann (2005), :func:`ros3_advance_ws` (docs/model.md §12; same workspace, Jacobian
reuse and error control, the quarter car's default for ``map`` and ``linear``).  The
valve alone (flow bench, :func:`ces_env.physics.valve.kernel.valve_run`, with its
analytic Jacobian) and the quarter car with its damper and valve
(:mod:`ces_env.physics.system_kernel`: the valve's slopes analytic, forward differences
in the car and its coupling to the valve, and forward differences for the reduced
fidelities) call :func:`ros2_advance_ws` or :func:`ros3_advance_ws` with their own
``rhs`` and a workspace kept from one control period to the next; :func:`ros2_advance`
is ROS2 on a fresh workspace (the tests call it).

The right-hand side is any ``@numba.njit`` function with the signature
``rhs(t, y, args, dydt) -> None`` (``args`` is a tuple of arrays and scalars that the rhs
unpacks, ``dydt`` is written in place).  A ``project(y, args) -> int`` function is applied
after each accepted substep (used to clamp pressures at the saturation pressure and flag
cavitation) and returns a bit mask of events that happened.

:func:`ros2_advance` and :func:`ros2_advance_ws` are compiled ``inline="always"``: each
model writes a small cached kernel that calls them with its own global ``rhs`` and
``project``.  A cached numba function must not take functions as *arguments*: its on-disk
index would hold references to dispatchers of a past process, and saving a new signature
then fails with "underlying object has vanished".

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

Every call has a work budget (:func:`work_budget`, :data:`WORK_BUDGET_BASE`): a call that
needs more substeps than that returns ``STATUS_WORK_BUDGET`` with the last accepted state
instead of grinding on, since the minimum step (1e-12 s + 1e-9 of the interval) allows a
billion substeps per control period.  Validated runs need at most a third of it.

Without an analytic Jacobian (``jacobian=None``) the Jacobian is formed by one-sided
finite differences (:func:`fd_columns`), with a per-component scale so that pressures
(1e6 Pa) and lifts (1e-4 m) are perturbed alike; a model's own Jacobian may take them in
some columns only.  The tiny dense LU with partial pivoting is written here
because numpy's ``linalg.solve`` allocates on every call and dominates the cost for 8-14
states; scipy cannot be called from compiled code.  A workspace may select instead a
block LU of ``W`` (:func:`_block_lu_factor`: the car states' block and the trailing
valve blocks apart, a Schur complement; docs/model.md §12), which pays for the full car's
46 states.  May import numba, numpy and :mod:`ces_env.common.validation`; no model.

Why it is over 700 lines: two integration loops with their shared workspace, dense and
block linear algebra, work budget and error reporting belong together (they share the
workspace layout); about 450 lines are code and the rest the documentation of the
methods, their coefficients, the workspace and every argument.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ces_env.common.validation import integer

GAMMA = 1.0 + 1.0 / math.sqrt(2.0)

#: Status codes returned by :func:`ros2_advance`.
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_TOO_SMALL = 2
#: The call needed more substeps than its work budget (:func:`work_budget`).
STATUS_WORK_BUDGET = 3

#: Work budget of one :func:`ros2_advance` / :func:`ros2_advance_ws` call, in substeps
#: (accepted and rejected together): ``(WORK_BUDGET_BASE + WORK_BUDGET_PER_MAX_SUBSTEP x
#: ceil(duration / h_max)) x max(1, sqrt(WORK_BUDGET_TOL / min(rtol, atol)))``
#: (:func:`work_budget`; 20 100 substeps for a 1 ms period at the default tolerances).
#: The tolerance factor is ROS2's order: a smooth solution needs ``tol^-1/2`` substeps
#: (measured: 229, 2 242 and 22 362 for 0.5 s of a damped oscillator at 1e-3, 1e-5 and
#: 1e-7).  Measured needs, the most substeps of one call: the test suite 6 444 (1 ms of
#: the valve slamming shut into cavitation, ``test_cavitation_is_clamped_and_flagged``;
#: next 549, the pilot stage on its bench), 1 489 at tolerance 1e-5 (149 after the
#: tolerance factor), ``make report`` 41 (dynamic, 1 ms) and 114 (the valve's step
#: response); 12 is typical of a current step.  The budget is 3 times the largest and
#: 36 times the next.  What exceeds it is an input outside the model's range: a negative
#: valve flow holds the inlet at the saturation pressure, and -30 L/min took 24 000
#: substeps per 1 ms period (4.8 million for 0.2 s, 17 million at larger flows) before
#: the budget existed.
WORK_BUDGET_BASE = 20000
#: See :data:`WORK_BUDGET_BASE`: substeps allowed per ``h_max`` of the call's duration.
WORK_BUDGET_PER_MAX_SUBSTEP = 100
#: See :data:`WORK_BUDGET_BASE`: the tolerance at and above which the budget is not
#: raised.
WORK_BUDGET_TOL = 1.0e-3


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


@numba.njit(cache=True)
def _lu_factor_at(a: np.ndarray, piv: np.ndarray, o: int, m: int) -> bool:
    """:func:`_lu_factor` of the diagonal block ``a[o:o+m, o:o+m]`` in place.

    Row exchanges stay inside the block's own columns; the pivots are stored block-local
    at ``piv[o:o+m]``.  False if the block is singular (a zero or non-finite pivot).
    """
    for k in range(o, o + m):
        p = k
        amax = abs(a[k, k])
        for i in range(k + 1, o + m):
            if abs(a[i, k]) > amax:
                amax = abs(a[i, k])
                p = i
        piv[k] = p - o
        if amax == 0.0 or not math.isfinite(amax):
            return False
        if p != k:
            for j in range(o, o + m):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, o + m):
            a[i, k] *= inv
            f = a[i, k]
            if f != 0.0:
                for j in range(k + 1, o + m):
                    a[i, j] -= f * a[k, j]
    return True


@numba.njit(cache=True)
def _lu_solve_at(a: np.ndarray, piv: np.ndarray, o: int, m: int, b: np.ndarray) -> None:
    """Solve ``A_oo x = b[o:o+m]`` in place with the factors of :func:`_lu_factor_at`."""
    for k in range(o, o + m):
        p = piv[k] + o
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(o + 1, o + m):
        s = b[i]
        for j in range(o, i):
            s -= a[i, j] * b[j]
        b[i] = s
    for i in range(o + m - 1, o - 1, -1):
        s = b[i]
        for j in range(i + 1, o + m):
            s -= a[i, j] * b[j]
        b[i] = s / a[i, i]


@numba.njit(cache=True)
def _block_lu_factor(a: np.ndarray, piv: np.ndarray, na: int, nb: int) -> bool:
    """Block LU of ``W = [[A, B], [C, D]]`` in place, ``D`` block-diagonal (docs/model.md §12).

    ``A`` is the leading ``na x na`` block (the car states), ``D`` the trailing
    ``(n - na)`` square made of diagonal blocks ``D_k`` of size ``nb`` with zeros between
    them (each valve block is coupled to the others only through the car states; the
    zeros are not read).  In place: ``D_k <- LU(D_k)`` (partial pivoting inside the
    block), ``C_k <- X_k = D_k^-1 C_k``, ``A <- S = A - sum_k B_k X_k`` (the Schur
    complement) and ``S <- LU(S)`` (partial pivoting inside S); ``B`` is kept.  Pivots
    block-local in ``piv`` (``piv[0:na]`` for S, ``piv[o:o+nb]`` for the block at
    ``o``).  False if a ``D_k`` or ``S`` is singular (the caller then factors W densely).
    """
    n = a.shape[0]
    for o in range(na, n, nb):
        if not _lu_factor_at(a, piv, o, nb):
            return False
        # X_k = D_k^-1 C_k: the block's rows over the car columns, as nb right-hand sides
        for k in range(o, o + nb):
            p = piv[k] + o
            if p != k:
                for j in range(na):
                    tmp = a[k, j]
                    a[k, j] = a[p, j]
                    a[p, j] = tmp
        for i in range(o + 1, o + nb):
            for r in range(o, i):
                f = a[i, r]
                if f != 0.0:
                    for j in range(na):
                        a[i, j] -= f * a[r, j]
        for i in range(o + nb - 1, o - 1, -1):
            for r in range(i + 1, o + nb):
                f = a[i, r]
                if f != 0.0:
                    for j in range(na):
                        a[i, j] -= f * a[r, j]
            inv = 1.0 / a[i, i]
            for j in range(na):
                a[i, j] *= inv
        # S -= B_k X_k (B_k is sparse: a car row sees few of the valve's states)
        for i in range(na):
            for r in range(o, o + nb):
                f = a[i, r]
                if f != 0.0:
                    for j in range(na):
                        a[i, j] -= f * a[r, j]
    return _lu_factor_at(a, piv, 0, na)


@numba.njit(cache=True)
def _block_lu_solve(a: np.ndarray, piv: np.ndarray, na: int, nb: int, b: np.ndarray) -> None:
    """Solve ``W x = b`` in place with the factors of :func:`_block_lu_factor`.

    ``z_k = D_k^-1 b_k``; ``S x_a = b_a - sum_k B_k z_k``; ``x_k = z_k - X_k x_a``.
    """
    n = a.shape[0]
    for o in range(na, n, nb):
        _lu_solve_at(a, piv, o, nb, b)
    for i in range(na):
        s = b[i]
        for j in range(na, n):
            s -= a[i, j] * b[j]
        b[i] = s
    _lu_solve_at(a, piv, 0, na, b)
    for i in range(na, n):
        s = b[i]
        for j in range(na):
            s -= a[i, j] * b[j]
        b[i] = s


@numba.njit(inline="always")
def _jacobian(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp) -> None:
    """Forward-difference Jacobian ``jac[i, j] = d f_i / d y_j``."""
    fd_columns(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp, 0, y.shape[0])


@numba.njit(inline="always")
def fd_columns(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp, lo, hi) -> None:
    """Forward differences in columns ``lo..hi-1`` of the Jacobian: one ``rhs`` each.

    ``jac[i, j] = (rhs(t, y + dy e_j)_i - f0_i) / dy`` with ``dy = 1e-7 max(|y_j|,
    yscale_j)``.  The generic Jacobian (:func:`ros2_advance_ws` with ``jacobian=None``) is
    all columns of it; a model's own ``jacobian`` may call it for the columns it has no
    analytic derivative of.

    Parameters
    ----------
    rhs : numba function
        ``rhs(t, y, args, dydt)`` (module docstring).
    t : float
        Time [s].
    y : ndarray
        State, shape (n,) (not changed).
    args : tuple
        Passed through to ``rhs``.
    f0 : ndarray
        ``rhs(t, y)``, shape (n,).
    yscale : ndarray
        Typical magnitude of each state, shape (n,) (sets the increments).
    jac : ndarray
        Shape (n, n); columns ``lo..hi-1`` are overwritten, every row.
    ytmp, ftmp : ndarray
        Scratch, shape (n,).
    lo, hi : int
        The columns, ``0 <= lo <= hi <= n``.
    """
    n = y.shape[0]
    for j in range(n):
        ytmp[j] = y[j]
    for j in range(lo, hi):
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


@numba.njit(inline="always")
def _form_jacobian(rhs, jacobian, t, y, args, f0, yscale, jac, ytmp, ftmp, stats) -> None:
    """The Jacobian at ``(t, y)`` into ``jac``: the model's own, or forward differences
    (``jacobian=None``); counted in ``stats[2]``."""
    if jacobian is None:
        _jacobian(rhs, t, y, args, f0, yscale, jac, ytmp, ftmp)
    else:
        jacobian(t, y, args, f0, yscale, jac, ytmp, ftmp)
    stats[2] += 1


@numba.njit(inline="always")
def _factor_w(w, jac, g, h, piv, na, nb, stats):
    """``w <- LU(I - g h jac)``: the block LU when ``na > 0`` (the dense one if a block is
    singular), else dense; counted in ``stats[5]`` when it exists.

    Returns ``(ok, lu_dense)``: False if W is singular or not finite; whether the stored
    factors are the dense LU.
    """
    n = w.shape[0]
    for i in range(n):
        for j in range(n):
            w[i, j] = -g * h * jac[i, j]
        w[i, i] += 1.0
    if stats.shape[0] > 5:
        stats[5] += 1
    lu_dense = na <= 0
    if not lu_dense and not _block_lu_factor(w, piv, na, nb):
        # a singular diagonal block: W again, with the dense LU's pivoting
        lu_dense = True
        for i in range(n):
            for j in range(n):
                w[i, j] = -g * h * jac[i, j]
            w[i, i] += 1.0
    if lu_dense and not _lu_factor(w, piv):
        return False, lu_dense
    return True, lu_dense


@numba.njit(inline="always")
def _solve_w(w, piv, lu_dense, na, nb, b) -> None:
    """Solve ``W x = b`` in place with the factors of :func:`_factor_w`."""
    if lu_dense:
        _lu_solve(w, piv, b)
    else:
        _block_lu_solve(w, piv, na, nb, b)


#: Layout of the float workspace of :func:`ros2_advance_ws` (see :func:`ros2_workspace`).
WS_H_NEXT = 0  # substep size to try first in the next call (0: start from h_max)
WS_JAC_AGE = 1  # accepted substeps since the stored Jacobian was formed (>= max: stale)
WS_H_LU = 2  # substep size of the stored LU factors of W (0: none)
WS_MAX_SUBSTEPS = 3  # work budget of a call, substeps (<= 0: the default, work_budget())
#: Block LU of W (:func:`_block_lu_factor`, docs/model.md §12): the leading dense block's
#: size ``na`` (the car states; 0: dense LU of the whole W) ...
WS_BLOCK_LEAD = 4
#: ... and the size ``nb`` of each trailing diagonal block (the valve blocks).
WS_BLOCK_SIZE = 5
WS_LU_DENSE = 6  # 1: the stored factors are a dense LU (the block LU met a singular block)
WS_HEADER = 7
#: Step-size hysteresis of :func:`ros2_advance_ws`: a proposed growth up to this factor
#: keeps the step (and so the LU factors of W) unchanged.
HOLD_FACTOR = 1.2


def ros2_workspace(n: int, max_substeps: int | None = None,
                   block: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A fresh workspace for :func:`ros2_advance_ws` on ``n`` states: ``(work, iwork)``.

    ``work`` (float64) holds the step size carried from call to call, the Jacobian's age,
    the work budget, the Jacobian, the LU factors of ``W = I - gamma h J`` and scratch
    vectors; ``iwork`` (int64) the pivots.  A fresh workspace makes the next call behave
    exactly like :func:`ros2_advance` (a Jacobian at the start, the first substep
    ``min(h_max, duration)``).  Keep one workspace per independent trajectory.

    Parameters
    ----------
    n : int
        Number of states.
    max_substeps : int, optional
        Work budget of every call on this workspace, substeps (accepted and rejected);
        None: the default of :func:`work_budget`.  Stored at ``work[WS_MAX_SUBSTEPS]``.
    block : tuple of int, optional
        ``(na, nb)``: factor ``W`` by blocks (:func:`_block_lu_factor`, docs/model.md §12),
        a leading dense ``na x na`` block (the car states) and trailing diagonal blocks of
        ``nb`` states each (the valve blocks, coupled to each other only through the
        leading states; the Jacobian must hold exact zeros between them).  ``1 <= na <
        n``, ``nb >= 1`` and ``n - na`` a multiple of ``nb``.  None: one dense LU of
        ``W`` (the default).  Stored at ``work[WS_BLOCK_LEAD]``, ``work[WS_BLOCK_SIZE]``.

    Returns
    -------
    work : ndarray
        Float workspace, shape ``(WS_HEADER + 2 n^2 + 8 n,)``.
    iwork : ndarray of int64
        The pivots, shape (n,).
    """
    n = integer("n", n, 1)
    work = np.zeros(WS_HEADER + 2 * n * n + 8 * n)
    work[WS_JAC_AGE] = 1.0e18
    if max_substeps is not None:
        work[WS_MAX_SUBSTEPS] = integer("max_substeps", max_substeps, 1)
    if block is not None:
        set_block_lu(work, n, block)
    return work, np.zeros(n, dtype=np.int64)


def set_block_lu(work: np.ndarray, n: int, block: tuple[int, int] | None) -> None:
    """Select the block LU (or the dense one) of ``W`` on workspaces of ``n`` states.

    Parameters
    ----------
    work : ndarray
        One workspace of :func:`ros2_workspace` (1-D) or a stack of them (rows); changed
        in place, and the stored LU factors are dropped (the next substep factors anew).
    n : int
        Number of states.
    block : tuple of int or None
        ``(na, nb)`` as for :func:`ros2_workspace`; None: the dense LU.
    """
    if block is None:
        na, nb = 0, 0
    else:
        if len(block) != 2:
            raise ValueError(f"block must be (na, nb), got {block!r}")
        na = integer("block[0] (na, leading dense block)", block[0], 1, n - 1)
        nb = integer("block[1] (nb, trailing block size)", block[1], 1, n - na)
        if (n - na) % nb != 0:
            raise ValueError(f"block: n - na = {n - na} trailing states are not a multiple "
                             f"of nb = {nb} (n = {n}, na = {na})")
    work[..., WS_BLOCK_LEAD] = float(na)
    work[..., WS_BLOCK_SIZE] = float(nb)
    work[..., WS_LU_DENSE] = 0.0
    work[..., WS_H_LU] = 0.0


def work_budget(duration_s: float, h_max_s: float, rtol: float = WORK_BUDGET_TOL,
                atol: float = WORK_BUDGET_TOL) -> int:
    """Default work budget of one integration call: substeps over ``duration_s`` [s].

    ``(WORK_BUDGET_BASE + WORK_BUDGET_PER_MAX_SUBSTEP * ceil(duration_s / h_max_s)) *
    max(1, sqrt(WORK_BUDGET_TOL / min(rtol, atol)))`` (:data:`WORK_BUDGET_BASE`, where
    the numbers are measured), the limit :func:`ros2_advance_ws` applies unless the
    workspace sets its own.

    Parameters
    ----------
    duration_s : float
        Length of the call's interval [s] (one control period).
    h_max_s : float
        Largest substep [s].
    rtol, atol : float
        The call's tolerances (a tighter tolerance needs more substeps).

    Returns
    -------
    int
        Accepted plus rejected substeps allowed.
    """
    return math.ceil(_budget(duration_s, h_max_s, rtol, atol))


@numba.njit(cache=True)
def _budget(duration, h_max, rtol, atol):
    """:func:`work_budget` as a float (compiled; the integrator's own formula)."""
    scale = max(1.0, math.sqrt(WORK_BUDGET_TOL / min(rtol, atol)))
    return (WORK_BUDGET_BASE + WORK_BUDGET_PER_MAX_SUBSTEP
            * math.ceil(duration / h_max - 1e-9)) * scale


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
    stats : ndarray of int64, shape (4,), (5,) or (6,)
        Incremented in place: accepted substeps, rejected substeps, Jacobians, event mask
        (bitwise OR of the ``project`` results); a fifth entry, when present, keeps the
        largest number of substeps (accepted and rejected) that one call took, a sixth
        counts the LU factorisations of ``W`` (one whenever h or J changed).

    Returns
    -------
    status : int
        ``STATUS_OK``, ``STATUS_NONFINITE`` (the state became NaN or inf; ``y`` holds the
        last finite state), ``STATUS_STEP_TOO_SMALL`` or ``STATUS_WORK_BUDGET`` (the call
        took more substeps than :func:`work_budget`; ``y`` holds the last accepted
        state).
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

    Same method, error control and return values as :func:`ros2_advance`.

    Parameters
    ----------
    rhs, project : numba functions
        ``rhs(t, y, args, dydt)`` and ``project(y, args) -> int`` (see module docstring).
    jacobian : numba function or None
        ``jacobian(t, y, args, f0, yscale, jac, ytmp, ftmp)`` writes ``jac[i, j] = d f_i
        / d y_j`` at ``(t, y)``: an analytic Jacobian of ``rhs`` (same ``args``), or one
        that is analytic in some columns and takes forward differences in others, for
        which it gets ``f0 = rhs(t, y)``, the state scales and two scratch vectors of
        length n (:func:`fd_columns`).  None selects the generic forward differences of
        ``_jacobian`` (one ``rhs`` per state).
    t0 : float
        Start time [s].
    y : ndarray
        State, overwritten with the state at ``t0 + duration``.
    duration : float
        Length of the interval [s] (one control period).
    h_max : float
        Largest substep [s].
    args : tuple
        Passed through to ``rhs``, ``project`` and ``jacobian``.
    yscale : ndarray
        Typical magnitude of each state (for the error norm and the Jacobian increments).
    atol, rtol : float
        Error tolerance, as for :func:`ros2_advance`.
    jac_max_age : int
        Accepted substeps after which the Jacobian is refreshed (and after every rejected
        substep).
    stats : ndarray of int64, shape (4,), (5,) or (6,)
        Incremented in place, as for :func:`ros2_advance`.
    work, iwork : ndarray
        From :func:`ros2_workspace`, kept by the caller between consecutive calls on the
        same trajectory.  They carry over (i) the step size that the error control
        proposed at the end of the previous call, so that an interval does not start with
        a too-large substep that gets rejected, (ii) the Jacobian and its age, so that a
        Jacobian is formed only every ``jac_max_age`` accepted substeps and after a
        rejection, not at every interval start, and (iii) the LU factors of W, reused
        while neither h nor J changed.  ROS2 is a W-method: any J keeps its second order,
        and a rejection still refreshes J where the dynamics change fast.

    Returns
    -------
    status : int
        A ``STATUS_*`` code, as for :func:`ros2_advance`.
    t_fail : float
        Time reached [s] (``t0 + duration`` on success).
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
    na = int(work[WS_BLOCK_LEAD])
    nb = int(work[WS_BLOCK_SIZE])
    lu_dense = na <= 0 or work[WS_LU_DENSE] != 0.0
    budget = work[WS_MAX_SUBSTEPS]
    if budget <= 0.0:
        budget = _budget(duration, h_max, rtol, atol)
    used = 0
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
            _form_jacobian(rhs, jacobian, t, y, args, f0, yscale, jac, ytmp, ftmp, stats)
            jac_age = 0
            h_lu = 0.0
        accepted = False
        while not accepted:
            if used >= budget:
                work[WS_H_LU] = 0.0
                if stats.shape[0] > 4 and used > stats[4]:
                    stats[4] = used
                return STATUS_WORK_BUDGET, t
            used += 1
            if h != h_lu:
                ok, lu_dense = _factor_w(w, jac, GAMMA, h, piv, na, nb, stats)
                if not ok:
                    work[WS_H_LU] = 0.0
                    return STATUS_NONFINITE, t
                work[WS_LU_DENSE] = 1.0 if lu_dense and na > 0 else 0.0
                h_lu = h
            for i in range(n):
                k1[i] = f0[i]
            _solve_w(w, piv, lu_dense, na, nb, k1)
            for i in range(n):
                ytmp[i] = y[i] + h * k1[i]
            rhs(t + h, ytmp, args, ftmp)
            for i in range(n):
                k2[i] = ftmp[i] - 2.0 * k1[i]
            _solve_w(w, piv, lu_dense, na, nb, k2)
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
                    _form_jacobian(rhs, jacobian, t, y, args, f0, yscale, jac, ytmp, ftmp,
                                   stats)
                    jac_age = 0
                    h_lu = 0.0
    work[WS_H_NEXT] = h
    work[WS_JAC_AGE] = jac_age
    work[WS_H_LU] = h_lu
    if stats.shape[0] > 4 and used > stats[4]:
        stats[4] = used
    return STATUS_OK, t


# ------------------------------------------------------------------------------------
# ROS34PW2: a third-order Rosenbrock W-method (docs/model.md §12)
# ------------------------------------------------------------------------------------
#: Coefficients of ROS34PW2 as published (Rang and Angermann, "New Rosenbrock W-methods
#: of order 3 for partial differential algebraic equations of index 1", BIT Numer. Math.
#: 45, 761-787, 2005, Table 4.3; the same digits as PETSc's ``TSROSWRA34PW2``): the
#: stage weights ``alpha_ij``, the stage couplings ``gamma_ij`` (diagonal gamma), the
#: weights ``b`` of the third-order solution and ``b_hat`` of the embedded second-order
#: one.  4 stages, order 3 for *any* matrix in place of the Jacobian (a W-method),
#: stiffly accurate (``b_i = alpha_4i + gamma_4i``) and so L-stable with the exact
#: Jacobian.  The integrator uses the transformed form (:data:`ROS3_A` ...) computed
#: from these below; tests/test_integrator.py checks the order conditions on them.
ROS3_GAMMA = 4.3586652150845900e-01
ROS3_ALPHA_TABLE = np.array([
    [0.0, 0.0, 0.0, 0.0],
    [8.7173304301691801e-01, 0.0, 0.0, 0.0],
    [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0]])
ROS3_GAMMA_TABLE = np.array([
    [ROS3_GAMMA, 0.0, 0.0, 0.0],
    [-8.7173304301691801e-01, ROS3_GAMMA, 0.0, 0.0],
    [-9.0338057013044082e-01, 5.4180672388095326e-02, ROS3_GAMMA, 0.0],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, ROS3_GAMMA]])
ROS3_B = np.array([2.4212380706095346e-01, -1.2232505839045147e+00,
                   1.5452602553351020e+00, 4.3586652150845900e-01])
ROS3_B_HAT = np.array([3.7810903145819369e-01, -9.6042292212423178e-02,
                       0.5, 2.1793326075422950e-01])


def _ros3_transformed() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The transformed tableau of ROS34PW2 (Hairer and Wanner, Solving ODEs II, 2nd ed.,
    1996, §IV.7, eq. 7.25): ``A = alpha Gamma^-1``, ``C = diag(1/gamma) - Gamma^-1``,
    ``m = b Gamma^-1``, ``e = (b - b_hat) Gamma^-1`` (the error estimate's weights)."""
    g_inv = np.linalg.inv(ROS3_GAMMA_TABLE)
    a = ROS3_ALPHA_TABLE @ g_inv
    c = np.diag(1.0 / np.diag(ROS3_GAMMA_TABLE)) - g_inv
    return a, c, ROS3_B @ g_inv, (ROS3_B - ROS3_B_HAT) @ g_inv


ROS3_A, ROS3_C, ROS3_M, ROS3_E = _ros3_transformed()
#: The stage times ``alpha_i = sum_j alpha_ij`` (fractions of the substep).
ROS3_ALPHA = ROS3_ALPHA_TABLE.sum(axis=1)
# scalars for the compiled code (numba freezes module globals as constants)
_A21 = float(ROS3_A[1, 0])
_A31, _A32 = float(ROS3_A[2, 0]), float(ROS3_A[2, 1])
_A41, _A42, _A43 = float(ROS3_A[3, 0]), float(ROS3_A[3, 1]), float(ROS3_A[3, 2])
_C21 = float(ROS3_C[1, 0])
_C31, _C32 = float(ROS3_C[2, 0]), float(ROS3_C[2, 1])
_C41, _C42, _C43 = float(ROS3_C[3, 0]), float(ROS3_C[3, 1]), float(ROS3_C[3, 2])
_E1, _E2, _E3, _E4 = (float(v) for v in ROS3_E)
_AL2, _AL3, _AL4 = float(ROS3_ALPHA[1]), float(ROS3_ALPHA[2]), float(ROS3_ALPHA[3])


@numba.njit(inline="always")
def ros3_advance_ws(rhs, project, jacobian, t0, y, duration, h_max, args, yscale, atol, rtol,
                    jac_max_age, stats, work, iwork):
    """:func:`ros2_advance_ws` with the third-order W-method ROS34PW2 (docs/model.md §12).

    Same arguments, workspace (:func:`ros2_workspace`: its eight scratch vectors hold
    the four stages), Jacobian reuse, work budget, statistics and return values as
    :func:`ros2_advance_ws`; only the method and its step-size exponent differ.  Each
    substep (Rang and Angermann 2005, in the transformed form of Hairer and Wanner
    §IV.7)::

        W = I - gamma h J,  gamma = 0.4358665215
        W k_i = gamma (f(t + alpha_i h, y_n + h sum_{j<i} a_ij k_j) + sum_{j<i} c_ij k_j)
        y_{n+1} = y_n + h sum_i m_i k_i      (= the fourth stage's point + h k_4)
        err = h sum_i e_i k_i                 (against the embedded second order)

    four right-hand sides (the first reused by a rejected retry), four solves and (when
    h or J changed) one LU of W per substep, where ROS2 takes two and two.  ROS34PW2 is a
    W-method: third order for any J, which is why the stale Jacobian of ``jac_max_age``
    and the missing ``df/dt`` of an explicit time dependence keep its order.  The step
    controller is :func:`ros2_advance_ws`'s with the exponent of a 3(2) pair, ``h_new =
    h min(2, 0.8 err^-1/3)`` (hold band :data:`HOLD_FACTOR`), rejection ``h max(0.2, 0.8
    err^-1/3)``; the error norm is the same, but it now estimates the error of the
    embedded *second*-order solution (ROS2's estimated its first-order one), so one
    tolerance means more accuracy here than there.  A workspace belongs to one method:
    its stored LU factors are of ``I - gamma h J`` with that method's gamma.

    Parameters
    ----------
    rhs, project : numba functions
        ``rhs(t, y, args, dydt)`` and ``project(y, args) -> int`` (module docstring).
    jacobian : numba function or None
        As for :func:`ros2_advance_ws`.
    t0 : float
        Start time [s].
    y : ndarray
        State, overwritten with the state at ``t0 + duration``.
    duration : float
        Length of the interval [s] (one control period).
    h_max : float
        Largest substep [s].
    args : tuple
        Passed through to ``rhs``, ``project`` and ``jacobian``.
    yscale : ndarray
        Typical magnitude of each state (for the error norm and the Jacobian increments).
    atol, rtol : float
        Error tolerance: a substep is accepted when ``max_i |err_i| / (atol * yscale_i
        + rtol * |y_i|) <= 1``.
    jac_max_age : int
        Accepted substeps after which the Jacobian is refreshed (and after every rejected
        substep).
    stats : ndarray of int64, shape (4,), (5,) or (6,)
        Incremented in place, as for :func:`ros2_advance`.
    work, iwork : ndarray
        From :func:`ros2_workspace`, kept by the caller between consecutive calls on the
        same trajectory (and the same method).

    Returns
    -------
    status : int
        A ``STATUS_*`` code, as for :func:`ros2_advance`.
    t_fail : float
        Time reached [s] (``t0 + duration`` on success).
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
    k3 = work[o + 3 * n:o + 4 * n]
    k4 = work[o + 4 * n:o + 5 * n]
    ytmp = work[o + 5 * n:o + 6 * n]
    ftmp = work[o + 6 * n:o + 7 * n]
    piv = iwork
    g = ROS3_GAMMA
    t = t0
    t_end = t0 + duration
    h = work[WS_H_NEXT]
    h = min(h_max, duration) if h <= 0.0 else min(h, h_max)
    h_lu = work[WS_H_LU]
    h_min = 1.0e-12 + 1.0e-9 * duration
    jac_age = work[WS_JAC_AGE]
    na = int(work[WS_BLOCK_LEAD])
    nb = int(work[WS_BLOCK_SIZE])
    lu_dense = na <= 0 or work[WS_LU_DENSE] != 0.0
    budget = work[WS_MAX_SUBSTEPS]
    if budget <= 0.0:
        budget = _budget(duration, h_max, rtol, atol)
    used = 0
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
            _form_jacobian(rhs, jacobian, t, y, args, f0, yscale, jac, ytmp, ftmp, stats)
            jac_age = 0
            h_lu = 0.0
        accepted = False
        while not accepted:
            if used >= budget:
                work[WS_H_LU] = 0.0
                if stats.shape[0] > 4 and used > stats[4]:
                    stats[4] = used
                return STATUS_WORK_BUDGET, t
            used += 1
            if h != h_lu:
                ok, lu_dense = _factor_w(w, jac, g, h, piv, na, nb, stats)
                if not ok:
                    work[WS_H_LU] = 0.0
                    return STATUS_NONFINITE, t
                work[WS_LU_DENSE] = 1.0 if lu_dense and na > 0 else 0.0
                h_lu = h
            for i in range(n):
                k1[i] = g * f0[i]
            _solve_w(w, piv, lu_dense, na, nb, k1)
            for i in range(n):
                ytmp[i] = y[i] + h * (_A21 * k1[i])
            rhs(t + _AL2 * h, ytmp, args, ftmp)
            for i in range(n):
                k2[i] = g * (ftmp[i] + _C21 * k1[i])
            _solve_w(w, piv, lu_dense, na, nb, k2)
            for i in range(n):
                ytmp[i] = y[i] + h * (_A31 * k1[i] + _A32 * k2[i])
            rhs(t + _AL3 * h, ytmp, args, ftmp)
            for i in range(n):
                k3[i] = g * (ftmp[i] + _C31 * k1[i] + _C32 * k2[i])
            _solve_w(w, piv, lu_dense, na, nb, k3)
            for i in range(n):
                ytmp[i] = y[i] + h * (_A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i])
            rhs(t + _AL4 * h, ytmp, args, ftmp)
            for i in range(n):
                k4[i] = g * (ftmp[i] + _C41 * k1[i] + _C42 * k2[i] + _C43 * k3[i])
            _solve_w(w, piv, lu_dense, na, nb, k4)
            err = 0.0
            for i in range(n):
                ytmp[i] += h * k4[i]  # stiffly accurate: y_{n+1} = stage 4's point + h k4
                e = abs(h * (_E1 * k1[i] + _E2 * k2[i] + _E3 * k3[i] + _E4 * k4[i])) / (
                    atol * yscale[i] + rtol * abs(ytmp[i]))
                if e > err:
                    err = e
            if not math.isfinite(err):
                err = 1.0e10
            if err <= 1.0:
                accepted = True
                if not _all_finite(ytmp):
                    work[WS_H_LU] = 0.0
                    return STATUS_NONFINITE, t
                for i in range(n):
                    y[i] = ytmp[i]
                t += h
                stats[0] += 1
                jac_age += 1
                stats[3] |= project(y, args)
                fac = 0.8 * max(err, 1.0e-6) ** (-1.0 / 3.0)
                if 1.0 <= fac <= HOLD_FACTOR:
                    fac = 1.0  # hold h: the LU factors of W stay valid
                h_new = min(h_max, h * min(2.0, fac))
                if cut and fac >= 1.0 and h_new < h_free:
                    h_new = h_free  # a step cut short to hit t_end says nothing new
                h = h_new
            else:
                stats[1] += 1
                cut = False
                h = h * max(0.2, 0.8 * err ** (-1.0 / 3.0))
                if h < h_min:
                    work[WS_H_LU] = 0.0
                    return STATUS_STEP_TOO_SMALL, t
                if jac_age > 0:  # retry with a Jacobian at this very point
                    _form_jacobian(rhs, jacobian, t, y, args, f0, yscale, jac, ytmp, ftmp,
                                   stats)
                    jac_age = 0
                    h_lu = 0.0
    work[WS_H_NEXT] = h
    work[WS_JAC_AGE] = jac_age
    work[WS_H_LU] = h_lu
    if stats.shape[0] > 4 and used > stats[4]:
        stats[4] = used
    return STATUS_OK, t


def compiled_entry(dispatcher, args: tuple):
    """The compiled entry of a numba ``dispatcher`` for exactly these argument types.

    Calling a dispatcher from Python resolves the type of every argument (about 0.15 us
    each, several us for a kernel with twenty arguments); the compiled overload's entry
    point skips that.  Later calls must pass arguments of the same types (the callers
    own their arrays: float64, C-contiguous).  Compiles (or loads from numba's cache)
    the overload for these types when none exists yet; runs nothing.

    Parameters
    ----------
    dispatcher : numba dispatcher
        An ``@numba.njit`` function.
    args : tuple
        Sample arguments whose numba types select the overload (not called).

    Returns
    -------
    callable
        The overload's entry point; call it with arguments of the same types.
    """
    sig = tuple(numba.typeof(a) for a in args)
    cres = dispatcher.overloads.get(sig)
    if cres is None:
        dispatcher.compile(sig)
        cres = dispatcher.overloads[sig]
    return cres.entry_point


class IntegrationError(RuntimeError):
    """Raised when the integrator diverges; carries the time and the last state.

    Parameters
    ----------
    message : str
        What failed; the time and the state are appended.
    time_s : float
        Simulation time at which the failure was detected [s].
    state : array_like
        The last finite state (copied).
    state_names : tuple of str
        Names of the state components, for the message; empty: the bare array.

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


#: What a work-budget failure usually means (the message of :func:`check_status`).
_OUT_OF_RANGE_HINT = (
    "the inputs are probably outside the model's range (a negative or far too large "
    "valve flow, a state or parameter edited far from any validated value, a gas volume "
    "bottomed by the stroke)")


def raise_first_failure(status: np.ndarray, t_fail: np.ndarray, y: np.ndarray,
                        state_names: tuple[str, ...], settings: dict[str, float]) -> None:
    """Raise :func:`check_status`'s error for the first car of a batch that failed.

    The ``raise_on_failure`` path of :meth:`ces_env.physics.system.QuarterCarSystem.step`
    and :meth:`ces_env.physics.full_car_system.FullCarSystem.step`.

    Parameters
    ----------
    status : ndarray of int
        Each car's status code (``STATUS_*``), shape (N,); at least one non-zero.
    t_fail : ndarray
        Each car's time reached [s], shape (N,).
    y : ndarray
        The cars' last finite states, shape (N, n).
    state_names : tuple of str
        Names of the states, for the message.
    settings : dict
        The keywords of :func:`check_status` that the batch's period and tolerances give
        (``duration_s`` [s], ``h_max_s`` [s], ``rtol``, ``atol``).
    """
    j = int(np.flatnonzero(status)[0])
    check_status(int(status[j]), float(t_fail[j]), y[j], state_names, **settings)


def check_status(status: int, t_fail: float, y: np.ndarray,
                 state_names: tuple[str, ...] = (), *, duration_s: float | None = None,
                 h_max_s: float | None = None, rtol: float = WORK_BUDGET_TOL,
                 atol: float = WORK_BUDGET_TOL, max_substeps: int | None = None) -> None:
    """Raise :class:`IntegrationError` for a non-OK status of :func:`ros2_advance`.

    Parameters
    ----------
    status : int
        The status code (``STATUS_*``).
    t_fail : float
        Time reached [s].
    y : ndarray
        The last finite state.
    state_names : tuple of str
        Names of the states, for the message.
    duration_s, h_max_s : float, optional
        The call's interval and largest substep [s]: a ``STATUS_WORK_BUDGET`` message
        then gives the budget (:func:`work_budget`) and the interval.
    rtol, atol : float
        The call's tolerances, for the budget.
    max_substeps : int, optional
        The workspace's own budget, when it set one.
    """
    if status == STATUS_OK:
        return
    if status == STATUS_WORK_BUDGET:
        if max_substeps is None and duration_s is not None and h_max_s is not None:
            max_substeps = work_budget(duration_s, h_max_s, rtol, atol)
        n = f"{max_substeps}" if max_substeps is not None else (
            f"its work budget ({WORK_BUDGET_BASE} + {WORK_BUDGET_PER_MAX_SUBSTEP} x "
            "ceil(dt / h_max), more at tolerances below 1e-3)")
        over = f" over dt = {duration_s:.6g} s" if duration_s is not None else (
            " in one control period")
        reason = (f"integration needed more than {n} substeps{over}; {_OUT_OF_RANGE_HINT}"
                  " (status STATUS_WORK_BUDGET)")
    else:
        reason = {
            STATUS_NONFINITE: "integrator diverged (non-finite state or derivative)",
            STATUS_STEP_TOO_SMALL: "integrator step size fell below its minimum",
        }.get(int(status), f"integrator failed with status {status}")
    raise IntegrationError(reason, t_fail, y, state_names)
