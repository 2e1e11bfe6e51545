"""Compiled arithmetic of the environment shell for a batch of cars: sensors, reward, ends.

Not physics: what an environment makes of the system outputs each control period, for
all N cars of a :class:`ces_env.physics.system.QuarterCarSystem` in one call.  Per car and step
it runs the ISO 2631 Wk filter on the body acceleration, the five reward terms, the
sensors (truth, bias, noise, quantisation, the deflection-rate estimator, road preview,
saturation at the sensor range, delay) and the episode's end (integration failure, end
stop crushed, a non-finite reward, the time limit).  The single and the batched
environment both use it (a single environment is a batch of one), so they cannot drift
apart.

The buffers are declared in :mod:`ces_env.physics.layout` (``SC_``, ``SK_``, ``SG_``, ``SN_``);
:class:`ShellBuffers` allocates and fills them.  The Wk filter runs through
:func:`ces_env.metrics.sos_step`, the loop :class:`ces_env.metrics.WeightingFilter` runs
too (``scipy.signal.sosfilt`` form); the road preview reads the road through
:func:`ces_env.roads.road_height_and_slope`, the one road interpolant, and fails the
episode (``FAIL_PREVIEW``) rather than read past the road's end.  The other formulas are
those of the env class docstring (tests check them against a Python reference).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np

from ces_env.metrics import sos_coefficients, sos_step
from ces_env.physics.layout import (
    F_RDX,
    F_RSTART,
    I_EVENTS,
    I_SKIP,
    I_STATUS,
    N_SC,
    N_SG,
    N_SK,
    N_SN,
    O_AS,
    O_CUR,
    O_DEFL,
    O_FTDYN,
    O_S,
    SC_AW,
    SC_CRUSH_HI,
    SC_CRUSH_LO,
    SC_HAS_PREV,
    SC_PREV_DEFL,
    SC_R_COMFORT,
    SC_R_EFFORT,
    SC_R_ROAD,
    SC_R_STOP,
    SC_R_TRAVEL,
    SC_RATE_EST,
    SC_REWARD,
    SC_ROAD_END,
    SC_W_COMFORT,
    SC_W_EFFORT,
    SC_W_ROAD,
    SC_W_STOP,
    SC_W_TRAVEL,
    SG_ALPHA,
    SG_DT,
    SK_DONE,
    SK_FAIL,
    SK_NOISE_POS,
    SK_STEP,
    SN_DEFL_POS,
    SN_DELAY,
    SN_IMPERFECT,
    SN_NOBS,
    SN_NOISE_ROWS,
    SN_NPREV,
    SN_NSOS,
    SN_NSTEPS,
    SN_RATE_POS,
    SN_STOP_MASK,
)
from ces_env.roads import road_height_and_slope

#: ``SK_DONE`` values.
RUNNING, TERMINATED, TRUNCATED = 0, 1, 2
#: ``SK_FAIL`` codes and what they mean (the env's ``info["failure"]`` says more).
FAIL_NONE, FAIL_INTEGRATION, FAIL_CRUSH, FAIL_NONFINITE, FAIL_PREVIEW = range(5)
FAILURES = {
    FAIL_INTEGRATION: "integration: the state became non-finite or the step too small",
    FAIL_CRUSH: "end stop crushed",
    FAIL_NONFINITE: "non-finite reward or observation (comfort filter or sensors)",
    FAIL_PREVIEW: "road preview beyond the end of the road",
}
#: The reward terms, in ``info["rewards"]`` order, and their columns of ``sc``.
REWARD_TERMS = {"comfort": SC_R_COMFORT, "road_holding": SC_R_ROAD, "travel": SC_R_TRAVEL,
                "end_stop": SC_R_STOP, "effort": SC_R_EFFORT}
assert list(REWARD_TERMS.values()) == list(range(SC_AW + 1, SC_REWARD)), \
    "ces_env.physics.layout.SHELL_CAR must keep a_w, the reward terms and their sum contiguous"
#: Rows of pre-drawn sensor noise per car (refilled from the car's RNG when used up).
NOISE_ROWS = 256


@numba.njit(cache=True)
def _offsets(icfg):
    """Offsets of the variable parts of ``cfg``: sos, low, high, std, bias, quant, preview."""
    k = icfg[SN_NSOS]
    m = icfg[SN_NOBS]
    o_sos = N_SG
    o_low = o_sos + 5 * k
    o_high = o_low + m
    o_std = o_high + m
    o_bias = o_std + m
    o_q = o_bias + m
    o_prev = o_q + m
    return o_sos, o_low, o_high, o_std, o_bias, o_q, o_prev


@numba.njit(cache=True)
def _observe(j, reset, out, envf, roads, sc, sk, cfg, icfg, noise, delay, obs):
    """Sensor readings of car j into its delay ring and ``obs[j]``.

    Returns FAIL_NONE, FAIL_NONFINITE (a reading is not finite) or FAIL_PREVIEW (a
    preview point lies beyond the car's road; nothing is written then).
    """
    o_sos, o_low, o_high, o_std, o_bias, o_q, o_prev = _offsets(icfg)
    m = icfg[SN_NOBS]
    n_prev = icfg[SN_NPREV]
    n_sens = m - n_prev
    d = icfg[SN_DELAY]
    step = sk[j, SK_STEP]
    slot = step % (d + 1)
    buf = delay[j, slot]
    imperfect = icfg[SN_IMPERFECT] != 0
    pos = sk[j, SK_NOISE_POS]
    status = FAIL_NONE
    for k in range(n_sens):
        src = icfg[N_SN + k]
        x = out[j, src]
        if imperfect:
            x += cfg[o_bias + k]
            if cfg[o_std + k] > 0.0:
                x += cfg[o_std + k] * noise[j, pos, k]
            q = cfg[o_q + k]
            if q > 0.0:
                x = np.round(x / q) * q
        buf[k] = x
        if not math.isfinite(x):
            status = FAIL_NONFINITE
    if imperfect:
        sk[j, SK_NOISE_POS] = pos + 1
    rate_pos = icfg[SN_RATE_POS]
    if rate_pos >= 0:
        dpos = icfg[SN_DEFL_POS]
        defl = buf[dpos] if dpos >= 0 else out[j, O_DEFL]
        if reset:
            sc[j, SC_RATE_EST] = 0.0
        elif sc[j, SC_HAS_PREV] != 0.0:
            alpha = cfg[SG_ALPHA]
            raw = (defl - sc[j, SC_PREV_DEFL]) / cfg[SG_DT]
            sc[j, SC_RATE_EST] = alpha * sc[j, SC_RATE_EST] + (1.0 - alpha) * raw
        sc[j, SC_PREV_DEFL] = defl
        sc[j, SC_HAS_PREV] = 1.0
        buf[rate_pos] = sc[j, SC_RATE_EST]
    if n_prev > 0:
        s = out[j, O_S]
        rs = envf[j, F_RSTART]
        rdx = envf[j, F_RDX]
        h0, _ = road_height_and_slope(s, rs, rdx, roads[j])
        for p in range(n_prev):
            sp = s + cfg[o_prev + p]
            if sp > sc[j, SC_ROAD_END]:
                return FAIL_PREVIEW
            h, _ = road_height_and_slope(sp, rs, rdx, roads[j])
            x = h - h0
            if imperfect and cfg[o_std + n_sens + p] > 0.0:
                x += cfg[o_std + n_sens + p] * noise[j, pos, n_sens + p]
            buf[n_sens + p] = x
    for k in range(m):
        x = buf[k]
        lo = cfg[o_low + k]
        hi = cfg[o_high + k]
        buf[k] = lo if x < lo else (hi if x > hi else x)
    shown = delay[j, (step - d if step > d else 0) % (d + 1)]
    for k in range(m):
        obs[j, k] = shown[k]
    return status


@numba.njit(cache=True)
def shell_reset(j, out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs):
    """Start car j's episode: clear its filter, terms and counters, write its first obs.

    Parameters
    ----------
    j : int
        Car index, ``0 <= j < N``.
    out, ints, envf, roads : ndarray
        The system's outputs, integers, per-car floats and road store, as for
        :func:`shell_step` (after the system's reset of car j).
    sc, sk, cfg, icfg, noise, delay, obs : ndarray
        The shell buffers of :func:`shell_step` (:meth:`ShellBuffers.args` gives all
        eleven arrays in this order); car j's filter state, reward terms, counters,
        delay ring and observation row are written.

    Returns
    -------
    int
        ``FAIL_NONE``, ``FAIL_NONFINITE`` (a reading is not finite) or ``FAIL_PREVIEW``
        (a preview point beyond the road); the caller raises on a non-zero one: a reset
        never starts a broken episode.
    """
    for k in range(SC_PREV_DEFL, N_SC + 2 * icfg[SN_NSOS]):  # the weights stay
        sc[j, k] = 0.0
    sk[j, SK_STEP] = 0
    sk[j, SK_DONE] = RUNNING
    sk[j, SK_FAIL] = FAIL_NONE
    return _observe(j, True, out, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)


@numba.njit(cache=True)
def _shell_car(j, out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs):
    """One car of :func:`shell_step`; returns 1 when its episode ended this step."""
    if ints[j, I_SKIP] != 0:
        return 0
    sk[j, SK_STEP] += 1
    v = sos_step(out[j, O_AS], cfg, N_SG, sc[j], N_SC, icfg[SN_NSOS])  # Wk comfort filter
    sc[j, SC_AW] = v
    f = out[j, O_FTDYN]
    # travel: deflection from the static ride height (env docstring, Rewards)
    d = out[j, O_DEFL]
    c = out[j, O_CUR]
    r_c = -sc[j, SC_W_COMFORT] * v * v
    r_rh = -sc[j, SC_W_ROAD] * f * f
    r_t = -sc[j, SC_W_TRAVEL] * d * d
    r_s = -sc[j, SC_W_STOP] if (ints[j, I_EVENTS] & icfg[SN_STOP_MASK]) != 0 else 0.0
    r_e = -sc[j, SC_W_EFFORT] * c * c
    total = r_c + r_rh + r_t + r_s + r_e
    fail = FAIL_NONE
    if ints[j, I_STATUS] != 0:
        fail = FAIL_INTEGRATION
    elif d < sc[j, SC_CRUSH_LO] or d > sc[j, SC_CRUSH_HI]:
        fail = FAIL_CRUSH
    if not (math.isfinite(total) and math.isfinite(v)):
        r_c = r_rh = r_t = r_s = r_e = total = 0.0
        sc[j, SC_AW] = 0.0
        if fail == FAIL_NONE:
            fail = FAIL_NONFINITE
    sc[j, SC_R_COMFORT] = r_c
    sc[j, SC_R_ROAD] = r_rh
    sc[j, SC_R_TRAVEL] = r_t
    sc[j, SC_R_STOP] = r_s
    sc[j, SC_R_EFFORT] = r_e
    sc[j, SC_REWARD] = total
    # a terminated car keeps its last observation: it is observed only when it did not fail
    if fail == FAIL_NONE:
        fail = _observe(j, False, out, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)
    if fail != FAIL_NONE:
        sk[j, SK_DONE] = TERMINATED
        sk[j, SK_FAIL] = fail
        return 1
    if sk[j, SK_STEP] >= icfg[SN_NSTEPS]:
        sk[j, SK_DONE] = TRUNCATED
        return 1
    return 0


@numba.njit(cache=True)
def shell_step(out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs):
    """Comfort filter, reward terms, observation and episode end of every car.

    Parameters
    ----------
    out, ints, envf, roads : ndarray
        The system's outputs (N, N_OUT), integers (N, N_I), per-car floats (N, N_F) and
        road store (N, L) after its step (:class:`ces_env.physics.system.QuarterCarSystem`).
        Cars with ``ints[j, I_SKIP]`` set are left alone.
    sc, sk : ndarray
        Per-car shell floats (N, N_SC + 2K: weights, crush limits, road end, estimator,
        ``a_w`` [m/s^2], the five reward terms and their sum, then the Wk filter state in
        transposed direct form II as ``scipy.signal.sosfilt``) and integers (N, N_SK:
        step count, done, failure code, noise position).
    cfg, icfg : ndarray
        Shared floats and integers (``SG_``/``SN_`` headers, then the Wk sections
        ``(b0, b1, b2, a1, a2)``, sensor ranges, noise std, bias, quantisation and
        preview distances; the observation's source columns).
    noise : ndarray (N, R, M)
        Pre-drawn standard normal variates per car (used when noise is configured).
    delay : ndarray float32 (N, D + 1, M)
        Ring of the last D + 1 readings per car.
    obs : ndarray float32 (N, M)
        Observations, written for cars that did not terminate (a terminated car keeps
        its last observation).

    Returns
    -------
    int
        The number of cars whose episode ended (terminated or truncated) this step.
    """
    n_done = 0
    for j in range(out.shape[0]):
        n_done += _shell_car(j, out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)
    return n_done


@numba.njit(cache=True, parallel=True)
def shell_step_parallel(out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs):
    """:func:`shell_step` with the cars spread over numba's threads (large batches).

    Parameters
    ----------
    out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs : ndarray
        As for :func:`shell_step`.

    Returns
    -------
    int
        The number of cars whose episode ended (terminated or truncated) this step.
    """
    n_done = 0
    for j in numba.prange(out.shape[0]):
        n_done += _shell_car(j, out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)
    return n_done


class ShellBuffers:
    """The buffers of :func:`shell_step` for N cars, filled from the env's settings.

    Parameters
    ----------
    n_cars : int
        Batch size N.
    sos : ndarray (K, 6)
        Wk sections as ``scipy.signal`` gives them.
    sources : sequence of int
        Per sensor, the output column it reads (``OUTPUT_NAMES`` index).
    low, high : sequence of float
        Sensor (then preview) saturation ranges, M entries.
    noise_std, bias, quantisation : sequence of float
        Per sensor [the sensor's unit].
    preview_m : sequence of float
        Preview distances ahead of the wheel [m].
    rate_pos, defl_pos : int
        Observation index of the deflection-rate estimate and of the deflection reading
        (-1: absent).
    alpha, dt : float
        Estimator coefficient ``exp(-2 pi f_c dt)`` and the control period [s].
    n_steps : int
        Steps per episode.
    delay_steps : int
        Sensor delay [steps].
    stop_mask : int
        Event bits of an end stop in contact.
    preview_noise_std_m : float
        White noise of every preview reading [m] (0: none).
    """

    def __init__(self, n_cars: int, sos: np.ndarray, sources, low, high, noise_std, bias,
                 quantisation, preview_m, rate_pos: int, defl_pos: int, alpha: float,
                 dt: float, n_steps: int, delay_steps: int, stop_mask: int,
                 preview_noise_std_m: float = 0.0) -> None:
        sos5 = sos_coefficients(sos)
        k = sos5.shape[0]
        m = len(low)
        n_sens = len(sources)
        n_prev = len(preview_m)
        if m != n_sens + n_prev or len(high) != m:
            raise ValueError("ShellBuffers: ranges must cover the sensors and the preview")
        pad = [0.0] * n_prev
        std = np.asarray(list(noise_std) + [float(preview_noise_std_m)] * n_prev, float)
        bia = np.asarray(list(bias) + pad, float)
        qua = np.asarray(list(quantisation) + pad, float)
        self.imperfect = bool(std.any() or bia.any() or qua.any())
        self.noisy = bool(std.any())
        self.cfg = np.ascontiguousarray(np.concatenate((
            [alpha, dt], sos5.ravel(), np.asarray(low, float), np.asarray(high, float),
            std, bia, qua, np.asarray(preview_m, float))))
        header = np.zeros(N_SN, np.int64)
        header[SN_NSOS] = k
        header[SN_NOBS] = m
        header[SN_NPREV] = n_prev
        header[SN_NSTEPS] = n_steps
        header[SN_RATE_POS] = rate_pos
        header[SN_DEFL_POS] = defl_pos
        header[SN_DELAY] = delay_steps
        header[SN_NOISE_ROWS] = NOISE_ROWS if self.noisy else 1
        header[SN_STOP_MASK] = stop_mask
        header[SN_IMPERFECT] = 1 if self.imperfect else 0
        self.icfg = np.concatenate((header, np.asarray(sources, np.int64)))
        self.n_cars = int(n_cars)
        self.sc = np.zeros((self.n_cars, N_SC + 2 * k))
        self.sk = np.zeros((self.n_cars, N_SK), np.int64)
        rows = int(header[SN_NOISE_ROWS])
        # preview columns only when the preview is noisy (the sensors' draws unchanged)
        cols = m if preview_noise_std_m > 0.0 else max(n_sens, 1)
        self.noise = np.zeros((self.n_cars, rows, cols))
        self.delay = np.zeros((self.n_cars, delay_steps + 1, m), np.float32)
        self.obs = np.zeros((self.n_cars, m), np.float32)
        self._n_sens = n_sens

    def refill_noise(self, j: int, rng: np.random.Generator) -> None:
        """Draw car j's next rows of standard normal sensor noise from its RNG.

        Nothing is drawn when no sensor has noise.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        rng : numpy.random.Generator
            Car j's generator.
        """
        if self.noisy:
            self.noise[j] = rng.standard_normal(self.noise.shape[1:])
            self.sk[j, SK_NOISE_POS] = 0

    def noise_exhausted(self) -> Sequence[int]:
        """Indices of the cars whose pre-drawn noise will not last another step."""
        if not self.noisy:
            return ()
        return np.flatnonzero(self.sk[:, SK_NOISE_POS] >= self.noise.shape[1])

    def car_noise_exhausted(self, j: int) -> bool:
        """Whether car j's pre-drawn noise will not last another step (the test of
        :meth:`noise_exhausted` for one car, without an index array: a single env's step).

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.

        Returns
        -------
        bool
        """
        return self.noisy and self.sk[j, SK_NOISE_POS] >= self.noise.shape[1]

    # -- per-car settings and named views (callers never index the buffers) ----------
    def set_car(self, j: int, weights: tuple[float, float, float, float, float],
                crush_lo_m: float, crush_hi_m: float) -> None:
        """Car j's reward weights and its end-stop crush limits.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        weights : tuple of 5 float
            Comfort, road holding, travel, end stop and effort, each over the square of
            its reference (times the control period with ``RewardConfig.per_second``).
        crush_lo_m, crush_hi_m : float
            Deflections beyond which the end stop counts as crushed [m] (the episode
            terminates with ``FAIL_CRUSH``).
        """
        self.sc[j, SC_W_COMFORT:SC_W_EFFORT + 1] = weights
        self.sc[j, SC_CRUSH_LO] = crush_lo_m
        self.sc[j, SC_CRUSH_HI] = crush_hi_m

    def set_road_end(self, j: int, end_m: float) -> None:
        """Distance of car j's last road sample [m] (the preview must stay before it).

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.
        end_m : float
            Road distance of the last sample [m].
        """
        self.sc[j, SC_ROAD_END] = end_m

    @property
    def reward(self) -> np.ndarray:
        """Each car's reward of its last step (a view)."""
        return self.sc[:, SC_REWARD]

    @property
    def weighted_acceleration(self) -> np.ndarray:
        """Each car's Wk-weighted body acceleration of its last step [m/s^2] (a view)."""
        return self.sc[:, SC_AW]

    def term(self, name: str) -> np.ndarray:
        """One reward term of every car (a view); ``name`` a key of :data:`REWARD_TERMS`.

        Parameters
        ----------
        name : str
            ``comfort``, ``road_holding``, ``travel``, ``end_stop`` or ``effort``.

        Returns
        -------
        ndarray (N,)
        """
        return self.sc[:, REWARD_TERMS[name]]

    @property
    def done(self) -> np.ndarray:
        """Each car's episode state: RUNNING, TERMINATED or TRUNCATED (a view)."""
        return self.sk[:, SK_DONE]

    @property
    def failure_code(self) -> np.ndarray:
        """Why each car terminated, a key of :data:`FAILURES` or 0 (a view)."""
        return self.sk[:, SK_FAIL]

    @property
    def steps(self) -> np.ndarray:
        """Steps since each car's reset (a view)."""
        return self.sk[:, SK_STEP]

    def summary(self, j: int) -> tuple[list[float], list[int]]:
        """Car j's ``[a_w, five reward terms, reward]`` and ``[steps, done, failure, -]``.

        Parameters
        ----------
        j : int
            Car index, ``0 <= j < N``.

        Returns
        -------
        floats : list of float
            ``a_w`` [m/s^2], the five terms of :data:`REWARD_TERMS` and their sum.
        ints : list of int
            Steps since the reset, ``SK_DONE`` state, ``SK_FAIL`` code, noise position.
        """
        return self.sc[j, SC_AW:SC_REWARD + 1].tolist(), self.sk[j].tolist()

    def args(self, system: Any) -> tuple:
        """The argument tuple of :func:`shell_step` on a system's arrays.

        Parameters
        ----------
        system : QuarterCarSystem
            The physics whose ``out``, ``ints``, ``envf`` and ``roads`` the shell reads.

        Returns
        -------
        tuple of ndarray
            ``(out, ints, envf, roads, sc, sk, cfg, icfg, noise, delay, obs)``.
        """
        return (system.out, system.ints, system.envf, system.roads, *self.buffers())

    def buffers(self) -> tuple:
        """The shell's own arrays, in the order the compiled kernels take them (after the
        system's, :meth:`args`).

        Returns
        -------
        tuple of ndarray
            ``(sc, sk, cfg, icfg, noise, delay, obs)``.
        """
        return self.sc, self.sk, self.cfg, self.icfg, self.noise, self.delay, self.obs
