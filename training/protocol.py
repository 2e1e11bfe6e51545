"""The seed protocol of ``ces-train``: which roads train, select and test an agent, and the
statistics over independent runs.

A road seed is a road realisation (``env.reset(seed=...)`` draws the ISO 8608 profile from
it).  Three disjoint sets:

======================  ==========================================  =====================
use                     road seeds                                  who
======================  ==========================================  =====================
training                the streams of ``1_000_000 (1 + g) +         the learner only
                        1000 s + k`` (run seed s < 1000, env index
                        k < 1000, g resumes so far); every later
                        episode of env k continues that stream
validation              :data:`VALIDATION_SEEDS` = 10 000 + j        periodic evaluation
                                                                     and best-model choice
test                    :data:`TEST_SEEDS` = 20 000 + j              final figures,
                                                                     ``ces-train evaluate``
======================  ==========================================  =====================

The validation roads choose the model that is kept, so figures on them are optimistic;
the test roads are never seen before the final evaluation.  ``ces-bench``'s own seeds
(0, 1, 2) are not training roads either.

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
