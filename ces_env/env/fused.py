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
body and the arguments of :func:`_fused_body`.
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
    """Command from ``action``, one period of ``physics``, then the shell (car 0).

    The signature of every kernel of :data:`FUSED_KERNELS`, less ``physics``.

    Parameters
    ----------
    physics : numba dispatcher
        The serial physics kernel (a ``step_*`` of :mod:`ces_env.physics.system_kernel`).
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
    if normalised:  # the expressions of action_to_current, in its order (bit-identical)
        a = min(max(action, -1.0), 1.0)
        envf[0, F_CMD] = lo + 0.5 * (a + 1.0) * (hi - lo)
    else:
        envf[0, F_CMD] = min(max(action, lo), hi)
    physics(y, envf, cp, vpar, static, roads, out, ints, work, iwork)
    return shell_step(out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)


# One cached kernel per physics kernel, each the body above (numba caches none that takes
# a compiled function as an argument); arguments as for _fused_body, less `physics`.
@numba.njit(cache=True)
def _fused_dynamic(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk, cfg,
                   icfg, noise, delay, obs, normalised, lo, hi, action):
    """``dynamic``, ROS2."""
    return _fused_body(step_dynamic, y, envf, cp, vpar, static, roads, out, ints, work,
                       iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi,
                       action)


@numba.njit(cache=True)
def _fused_dynamic_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk,
                        cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """``dynamic``, ROS34PW2."""
    return _fused_body(step_dynamic_ros3, y, envf, cp, vpar, static, roads, out, ints,
                       work, iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo,
                       hi, action)


@numba.njit(cache=True)
def _fused_map(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk, cfg, icfg,
               noise, delay, obs, normalised, lo, hi, action):
    """``map``, ROS2."""
    return _fused_body(step_map, y, envf, cp, vpar, static, roads, out, ints, work, iwork,
                       sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi, action)


@numba.njit(cache=True)
def _fused_map_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk, cfg,
                    icfg, noise, delay, obs, normalised, lo, hi, action):
    """``map``, ROS34PW2."""
    return _fused_body(step_map_ros3, y, envf, cp, vpar, static, roads, out, ints, work,
                       iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi,
                       action)


@numba.njit(cache=True)
def _fused_linear(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk, cfg,
                  icfg, noise, delay, obs, normalised, lo, hi, action):
    """``linear``, ROS2."""
    return _fused_body(step_linear, y, envf, cp, vpar, static, roads, out, ints, work,
                       iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo, hi,
                       action)


@numba.njit(cache=True)
def _fused_linear_ros3(y, envf, cp, vpar, static, roads, out, ints, work, iwork, sc, sk,
                       cfg, icfg, noise, delay, obs, normalised, lo, hi, action):
    """``linear``, ROS34PW2."""
    return _fused_body(step_linear_ros3, y, envf, cp, vpar, static, roads, out, ints,
                       work, iwork, sc, sk, cfg, icfg, noise, delay, obs, normalised, lo,
                       hi, action)


#: The fused kernel of each serial physics kernel, called as :func:`_fused_body` is (less
#: its ``physics``); a parallel kernel has none (a batch of one is serial).
FUSED_KERNELS = {step_dynamic: _fused_dynamic, step_dynamic_ros3: _fused_dynamic_ros3,
                 step_map: _fused_map, step_map_ros3: _fused_map_ros3,
                 step_linear: _fused_linear, step_linear_ros3: _fused_linear_ros3}
