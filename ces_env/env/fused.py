"""The single environment's step in one compiled call: action, physics and shell fused.

A single environment is a batch of one (:class:`ces_env.env.batch.CarBatch`), and its
step is otherwise three calls from Python: the action mapping
(:func:`ces_env.env.batch.action_to_current`), the physics kernel
(:mod:`ces_env.physics.system_kernel`) and the shell (:func:`ces_env.env.shell.shell_step`).
For a car whose physics costs a few microseconds (``map``, ``linear``) the Python around
them is a good part of a step.  The kernels here do all three in one compiled call: they
map the action to the current exactly as :func:`ces_env.env.batch.action_to_current`
does, write it as the command, then call the same compiled physics and shell kernels, so
the step is bit for bit the unfused one (``tests/test_env.py`` checks it).  What the
call saves, and what it cannot, is measured in docs/speed.md
(``benchmarks/env_step_cost.py``).

numba does not cache a function that takes another compiled function as an argument,
hence one small cached kernel per physics kernel (:data:`FUSED_KERNELS`), all with the
body of :func:`_fused_body`.
"""

from __future__ import annotations

import numba

from ces_env.env.shell import shell_step
from ces_env.physics.layout import F_CMD
from ces_env.physics.system_kernel import (
    step_dynamic,
    step_dynamic_ros3,
    step_linear,
    step_linear_ros3,
    step_map,
    step_map_ros3,
)


@numba.njit(inline="always")
def _fused_body(physics, y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk,
                cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """Command from ``action``, one period of ``physics``, then the shell (car 0)."""
    if normalised:  # the expressions of action_to_current, in its order (bit-identical)
        a = min(max(action, -1.0), 1.0)
        envf[0, F_CMD] = lo + 0.5 * (a + 1.0) * (hi - lo)
    else:
        envf[0, F_CMD] = min(max(action, lo), hi)
    physics(y, envf, cp, vpar, static, roads, out, ints, work, iwork)
    return shell_step(out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)


@numba.njit(cache=True)
def fused_step_dynamic(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk,
                       cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """One step of a single ``dynamic`` environment (ROS2): action, physics, shell.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        The system's arrays, as for :func:`ces_env.physics.system_kernel.step_dynamic`
        (a batch of one car).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell's buffers, as for :func:`ces_env.env.shell.shell_step`.
    normalised : bool
        The action is normalised to [-1, 1] (``action_mode="normalised"``); else amperes.
    lo, hi : float
        The solenoid's current range [A].
    action : float
        The action, finite (the caller checks it); clipped into its box.

    Returns
    -------
    int
        1 when the episode ended this step, else 0 (as :func:`shell_step`).
    """
    return _fused_body(step_dynamic, y, envf, cp, vpar, static, roads, out, ints, work,
                       iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi,
                       action)


@numba.njit(cache=True)
def fused_step_dynamic_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc,
                            sk, cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """:func:`fused_step_dynamic` with ROS34PW2 (``integrator="ros3"``).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        The system's arrays (:func:`fused_step_dynamic`).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell's buffers (:func:`fused_step_dynamic`).
    normalised : bool
        The action is normalised to [-1, 1]; else amperes.
    lo, hi : float
        The solenoid's current range [A].
    action : float
        The action, finite; clipped into its box.

    Returns
    -------
    int
        1 when the episode ended this step, else 0.
    """
    return _fused_body(step_dynamic_ros3, y, envf, cp, vpar, static, roads, out, ints,
                       work, iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo,
                       hi, action)


@numba.njit(cache=True)
def fused_step_map(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk, cfg,
                   icfg, noise, delay, obs, normalised, lo, hi, action):
    """:func:`fused_step_dynamic` for the ``map`` fidelity (ROS2).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        The system's arrays (:func:`fused_step_dynamic`).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell's buffers (:func:`fused_step_dynamic`).
    normalised : bool
        The action is normalised to [-1, 1]; else amperes.
    lo, hi : float
        The solenoid's current range [A].
    action : float
        The action, finite; clipped into its box.

    Returns
    -------
    int
        1 when the episode ended this step, else 0.
    """
    return _fused_body(step_map, y, envf, cp, vpar, static, roads, out, ints, work, iwork,
                       sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi, action)


@numba.njit(cache=True)
def fused_step_map_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk,
                        cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """:func:`fused_step_dynamic` for the ``map`` fidelity with ROS34PW2.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        The system's arrays (:func:`fused_step_dynamic`).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell's buffers (:func:`fused_step_dynamic`).
    normalised : bool
        The action is normalised to [-1, 1]; else amperes.
    lo, hi : float
        The solenoid's current range [A].
    action : float
        The action, finite; clipped into its box.

    Returns
    -------
    int
        1 when the episode ended this step, else 0.
    """
    return _fused_body(step_map_ros3, y, envf, cp, vpar, static, roads, out, ints, work,
                       iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi,
                       action)


@numba.njit(cache=True)
def fused_step_linear(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk,
                      cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """:func:`fused_step_dynamic` for the ``linear`` fidelity (ROS2).

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        The system's arrays (:func:`fused_step_dynamic`).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell's buffers (:func:`fused_step_dynamic`).
    normalised : bool
        The action is normalised to [-1, 1]; else amperes.
    lo, hi : float
        The solenoid's current range [A].
    action : float
        The action, finite; clipped into its box.

    Returns
    -------
    int
        1 when the episode ended this step, else 0.
    """
    return _fused_body(step_linear, y, envf, cp, vpar, static, roads, out, ints, work,
                       iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi,
                       action)


@numba.njit(cache=True)
def fused_step_linear_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc,
                           sk, cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """:func:`fused_step_dynamic` for the ``linear`` fidelity with ROS34PW2.

    Parameters
    ----------
    y, envf, cp, vpar, static, roads, out, ints, work, iwork : ndarray
        The system's arrays (:func:`fused_step_dynamic`).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell's buffers (:func:`fused_step_dynamic`).
    normalised : bool
        The action is normalised to [-1, 1]; else amperes.
    lo, hi : float
        The solenoid's current range [A].
    action : float
        The action, finite; clipped into its box.

    Returns
    -------
    int
        1 when the episode ended this step, else 0.
    """
    return _fused_body(step_linear_ros3, y, envf, cp, vpar, static, roads, out, ints,
                       work, iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo,
                       hi, action)


#: The fused kernel of each serial physics kernel (a parallel kernel has none: a batch of
#: one is serial).
FUSED_KERNELS = {step_dynamic: fused_step_dynamic, step_dynamic_ros3: fused_step_dynamic_ros3,
                 step_map: fused_step_map, step_map_ros3: fused_step_map_ros3,
                 step_linear: fused_step_linear, step_linear_ros3: fused_step_linear_ros3}
