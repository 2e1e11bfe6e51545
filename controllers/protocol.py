"""The seed protocol: which roads train, select and test an agent or a law, and the
statistics over roads and over independent runs.

Used by ``ces-train`` and by ``ces-bench``'s agent evaluation section, so it lives in
:mod:`controllers` (the report may not import :mod:`training`); :mod:`training.protocol`
re-exports every name.

A road seed is a road realisation (``env.reset(seed=...)`` draws the ISO 8608 profile from
it).  Disjoint sets:

======================  ============================================  ======================
use                     road seeds                                    who
======================  ============================================  ======================
training                the streams of ``1_000_000 (1 + g) +           the learner only
                        1000 s + k`` (run seed s < 1000, env index
                        k < 1000, g resumes so far); every later
                        episode of env k continues that stream
validation              :data:`VALIDATION_SEEDS` = 10 000 + j          periodic evaluation
                                                                       and best-model choice
training-time test      :data:`TEST_SEEDS` = 20 000 + j                the test figures
                                                                       ``ces-train train``
                                                                       prints at the end of
                                                                       every run
calibration             :data:`CALIBRATION_SEED_BASE` = 30 000 + j     the best constant
                                                                       current of a
                                                                       deployable yardstick
reserved test           :data:`RESERVED_TEST_SEED_BASE` = 40 000 + j   the claims:
                                                                       ``ces-train
                                                                       evaluate`` and
                                                                       ``ces-bench``'s
                                                                       agent section
======================  ============================================  ======================

The validation roads choose the model that is kept, so figures on them are optimistic.
The training-time test roads are seen at the end of every run, by whoever trains, so
after a few rounds of recipes they are no longer fresh (issue 21 found the first
shipped agent's gain on 20 000-20 004 did not hold on new roads).  Claims about an
agent or a law are therefore made only on the *reserved* test roads: nothing trains,
validates, tunes gains (seeds 0-2), calibrates the road-relative reward's yardstick
(seeds 100-119) or chooses a recipe on them; ``ces-train evaluate`` plays
:data:`DEFAULT_TEST_ROADS` of them per scenario by default (so does ``ces-bench``'s
agent evaluation section), and every comparison is
paired (all controllers on the same roads), with a 95 % paired-bootstrap interval
(:func:`paired_ratio_ci`).  The best constant current is searched twice: on the test
roads themselves (the strictest yardstick, the one a goal is judged against) and on
the calibration roads (the current one would actually fit and ship); both are
reported.  ``ces-bench``'s own seeds (0, 1, 2) are not training roads either.

Single-seed RL results do not reproduce: ``--seeds N`` trains N independent runs (run
seeds ``first .. first + N - 1``) and reports the mean over runs with a 95 % percentile
bootstrap interval (:func:`bootstrap_ci`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: First training road seed; every training seed is at least this (module docstring).
TRAIN_ROAD_SEED_BASE = 1_000_000
#: Road seeds of the periodic evaluation (model selection).
VALIDATION_SEED_BASE = 10_000
#: Road seeds of the final test.
TEST_SEED_BASE = 20_000
#: Most environments per run and most run seeds (the training seeds stay disjoint).
MAX_ENVS = 1000
MAX_RUN_SEED = 999


def validation_seeds(n: int) -> list[int]:
    """The first ``n`` validation road seeds.

    Parameters
    ----------
    n : int
        How many.

    Returns
    -------
    list of int
        ``VALIDATION_SEED_BASE + j`` for ``j < n``.
    """
    return [VALIDATION_SEED_BASE + j for j in range(int(n))]


def held_out_seeds(n: int) -> list[int]:
    """The first ``n`` test road seeds (named so that pytest does not collect it).

    Parameters
    ----------
    n : int
        How many.

    Returns
    -------
    list of int
        ``TEST_SEED_BASE + j`` for ``j < n``.
    """
    return [TEST_SEED_BASE + j for j in range(int(n))]


VALIDATION_SEEDS = validation_seeds(5)
TEST_SEEDS = held_out_seeds(10)
#: First calibration road seed (the best constant current searched off the test roads).
CALIBRATION_SEED_BASE = 30_000
#: First reserved test road seed (the claims; module docstring).
RESERVED_TEST_SEED_BASE = 40_000
#: Seeds in each of the two ranges above (the next range starts there).
SEED_RANGE_SIZE = 10_000
#: Reserved test roads per scenario of ``ces-train evaluate`` by default.
DEFAULT_TEST_ROADS = 20


def _seed_range(base: int, n: int, what: str) -> list[int]:
    n = int(n)
    if not 1 <= n <= SEED_RANGE_SIZE:
        raise ValueError(f"{what}: n = {n} is outside the allowed range [1, "
                         f"{SEED_RANGE_SIZE}]")
    return [base + j for j in range(n)]


def calibration_seeds(n: int) -> list[int]:
    """The first ``n`` calibration road seeds.

    Parameters
    ----------
    n : int
        How many, in [1, :data:`SEED_RANGE_SIZE`].

    Returns
    -------
    list of int
        ``CALIBRATION_SEED_BASE + j`` for ``j < n``.
    """
    return _seed_range(CALIBRATION_SEED_BASE, n, "calibration_seeds")


def reserved_test_seeds(n: int = DEFAULT_TEST_ROADS) -> list[int]:
    """The first ``n`` reserved test road seeds (the roads claims are made on).

    Parameters
    ----------
    n : int
        How many, in [1, :data:`SEED_RANGE_SIZE`].

    Returns
    -------
    list of int
        ``RESERVED_TEST_SEED_BASE + j`` for ``j < n``.
    """
    return _seed_range(RESERVED_TEST_SEED_BASE, n, "reserved_test_seeds")


def training_road_seed(run_seed: int, generation: int = 0) -> int:
    """The road seed of env 0 of a run (env k gets this + k).

    Parameters
    ----------
    run_seed : int
        In [0, :data:`MAX_RUN_SEED`].
    generation : int
        0 for a fresh run, incremented by every resume (a resumed run drives new roads).

    Raises
    ------
    ValueError
        A run seed out of range.
    """
    if not 0 <= int(run_seed) <= MAX_RUN_SEED:
        raise ValueError(f"run seed {run_seed} must be in [0, {MAX_RUN_SEED}]")
    return TRAIN_ROAD_SEED_BASE * (1 + int(generation)) + 1000 * int(run_seed)


def bootstrap_ci(values: Sequence[float], level: float = 0.95, n_boot: int = 10_000,
                 seed: int = 0) -> tuple[float, float, float]:
    """Mean of ``values`` and its percentile bootstrap interval.

    Parameters
    ----------
    values : sequence of float
        One figure per independent run (NaN entries are dropped).
    level : float
        Coverage of the interval (0.95: the 2.5 and 97.5 percentiles).
    n_boot : int
        Bootstrap resamples.
    seed : int
        Seed of the resampling (the interval is reproducible).

    Returns
    -------
    mean, low, high : float
        ``low`` and ``high`` are NaN with fewer than two values.
    """
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(int(n_boot), x.size))].mean(axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [a, 1.0 - a])
    return mean, float(lo), float(hi)


def paired_ratio_ci(x: Sequence[float], y: Sequence[float], level: float = 0.95,
                    n_resamples: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """``mean(x) / mean(y) - 1`` over paired samples and its bootstrap interval.

    ``x[j]`` and ``y[j]`` are two controllers' figures on the same road ``j`` (a paired
    comparison: the road's own roughness cancels); roads are resampled with
    replacement, keeping the pairs, by :func:`scipy.stats.bootstrap` (``paired=True``,
    bias-corrected and accelerated, ``BCa``; the percentile interval where BCa is
    undefined, e.g. when every pair gives the same ratio).

    Parameters
    ----------
    x, y : sequence of float
        Paired figures (e.g. Wk RMS of an agent and of the best constant current),
        same length >= 2, finite, ``y`` with a positive mean.
    level : float
        Coverage of the interval, in (0, 1).
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Seed of the resampling (the interval is reproducible).

    Returns
    -------
    change, low, high : float
        The relative change and its interval (``-0.05``: x is 5 % below y).

    Raises
    ------
    ValueError
        Unequal lengths, fewer than two pairs, or non-finite values.
    """
    import warnings

    from scipy import stats

    a = np.asarray(x, float)
    b = np.asarray(y, float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"paired_ratio_ci: x and y must be 1-D of one length, got shapes "
                         f"{a.shape} and {b.shape}")
    if a.size < 2:
        raise ValueError(f"paired_ratio_ci: {a.size} pair(s); a paired interval needs >= 2")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("paired_ratio_ci: x and y must be finite")
    if not 0.0 < level < 1.0:
        raise ValueError(f"paired_ratio_ci: level = {level!r} is outside (0, 1)")

    def change(u, v, axis=-1):
        return np.mean(u, axis=axis) / np.mean(v, axis=axis) - 1.0

    point = float(change(a, b))
    lo = hi = math.nan
    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = stats.bootstrap((a, b), change, paired=True, vectorized=True,
                                  confidence_level=level, n_resamples=int(n_resamples),
                                  method=method, rng=np.random.default_rng(seed))
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            break
    if not (math.isfinite(lo) and math.isfinite(hi)):  # every resample alike
        lo = hi = point
    return point, lo, hi
