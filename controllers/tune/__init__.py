"""Gain tuning of the semi-active laws on the real valve: ``python -m controllers.tune``.

The textbook defaults of :mod:`controllers.laws` (critical dampings, an equal blend, the
geometric-mean crossover, the full current range) ignore the valve's lag and its
reachable force band.  :func:`tune` finds each law's gains by a search instead, so the
defaults can be re-derived whenever the car or the valve changes:

1. **Baseline.**  The best constant current (:func:`controllers.harness.best_constant_current`,
   the steady-map current grid) on the same roads gives the reference values of the
   objective (:class:`Baseline`).
2. **Search** on the cheap ``map`` fidelity (quasi-static valve) with common random roads:
   every set of gains runs on the same seeds, so differences between gains are not road
   noise.  The gains are mapped onto the unit cube (log scale for the gains that span a
   decade or more, :class:`Variable`); a coarse grid over the whole box picks a start,
   then a bounded local refinement finishes: :func:`scipy.optimize.minimize_scalar`
   (``method="bounded"``, Brent) between the grid neighbours for one gain, bounded
   Nelder-Mead (:func:`scipy.optimize.minimize`) from the best grid point for two
   (:func:`minimise`).  The grid makes the search global enough for the on-off laws,
   whose objectives are not smooth; the refinement gives the last digits cheaply.
3. **Check.**  The best gains, the derived defaults and the baseline are re-evaluated on
   the ``dynamic`` fidelity (the valve with its lag) and both values are reported: a
   ranking that holds on ``map`` but not on ``dynamic`` is a finding, not a bug.

Objectives (:data:`OBJECTIVES`; all are minimised, means over the seeds):

``comfort`` [m/s^2]
    ``J = a_wk (1 + P max(0, x / x_ref - (1 + tol)))``: the Wk-weighted RMS body
    acceleration ``awk_rms_m_s2``, with a penalty once the dynamic travel ``x``
    (``travel_dynamic_rms_m`` where the metrics table has it, else ``deflection_rms_m``)
    exceeds that of the best constant current for comfort, ``x_ref``, by more than
    ``tol = 10 %``.  ``P`` (``penalty_weight``, default 10) makes 1 % of excess travel
    cost 10 % of ``J``: an exterior penalty that keeps the function continuous for the
    local search while acting almost as a hard constraint.
``road_holding`` [-]
    ``J = tyre_load_rms_ratio``, the RMS dynamic tyre load over the static load
    (no travel constraint: stiffer damping, which road holding wants, lowers travel).
``balanced`` [-]
    ``J = (w a_wk / a_ref + (1 - w) F / F_ref) (1 + P max(0, x / x_ref - (1 + tol)))``,
    each metric normalised by its best constant current's value (``a_ref``, ``F_ref``),
    ``w = comfort_share`` (default 0.5), the travel penalty as ``comfort``.

Tuned laws (:data:`LAWS`; the gains are constructor keywords of the law classes):

* ``skyhook`` (:class:`~controllers.laws.SkyhookContinuous`): ``c_sky_n_s_per_m`` in
  0.1-4 x the body's critical damping ``2 sqrt(k_s m_s)``, log scale;
* ``groundhook`` (:class:`~controllers.laws.GroundhookContinuous`): ``c_gnd_n_s_per_m`` in
  0.1-4 x the wheel-hop critical damping ``2 sqrt((k_s + k_t) m_u)``, log scale;
* ``hybrid`` (:class:`~controllers.laws.HybridSkyGround`): ``alpha`` in [0, 1] and a gain
  scale ``s`` in 0.1-4 (log), ``c_sky = s 2 sqrt(k_s m_s)``,
  ``c_gnd = s 2 sqrt((k_s + k_t) m_u)``;
* ``add`` (:class:`~controllers.laws.ADD`): the hard current ``high_current_a`` in
  ``[i_min + 5 % of the range, i_max]`` (ADD has no gain; its one degree of freedom on
  this valve is how hard "hard" is);
* ``sh_add`` (:class:`~controllers.laws.MixedSHADD`): ``crossover_rad_s`` in 0.05-4 x
  ``sqrt(w_body w_hop)`` (log) and ``high_current_a`` as ``add``;
* ``lqr`` (:class:`~controllers.lqr.ClippedLQR`): ``road_holding_weight`` in 1e-3-100 and
  ``travel_weight`` in 1e-3-10 (log), with ``comfort_weight = 1`` (only ratios matter);
* ``passive`` (:class:`~controllers.laws.PassiveConstant`): ``current_a`` over the current
  range; not tuned by default, it checks the search against a brute-force grid.

The hybrid's ``alpha`` and its two gains are redundant (the force depends only on
``alpha c_sky`` and ``(1 - alpha) c_gnd``), hence one blend and one scale: every pair of
those products inside the box is reachable, with no flat direction for Nelder-Mead to
wander along.  The objectives of the on-off laws and of the clipped LQR are rough at the
0.1-0.5 % level (switching instants move with the gains), so the last digits of their
refinement lie within that roughness; a best value on a bound of the box is reported
(:attr:`TuneResult.at_bounds`).

Cost: one evaluation is one episode per seed (about 0.2 s per 10-s ``map`` episode on
one core).  On the 2-core development machine, one process, a full run of the six laws
on three 10-s seeds (about 200 evaluations and the two best-constant searches) took
3 min, ``--quick`` 1.6 min; ``--processes 2`` runs the grid batches and the baselines in
parallel, ``--executor ray [--address ADDRESS]`` runs them as Ray tasks
(:mod:`controllers.executors`; the values are the same as a local run's, so the search
takes the same path).  The gains are tuned in ``oracle`` mode unless ``--mode sensors``
is given.

Search (``search=``, ``--search``): ``grid`` (default) is the grid and local refinement
above; ``optuna`` is Optuna's TPE sampler (``pip install "ces-env[search]"``) for
``--trials N`` gain sets (default: the grid search's budget), asked in batches of
``--trials-per-batch`` (default 4) that run as one harness call each, seeded
(``--search-seed``) so a run repeats exactly.  The batch size is a search option, not the
number of workers: the same command gives the same history on a laptop and on a cluster.
Every evaluated set of gains and its value is kept in :attr:`TuneResult.history`, saved
with the best gains in the gains file.

The shipped tuned gains live in ``controllers/data/tuned_gains.json``
(:data:`DEFAULT_GAINS_PATH`, package data), read by :func:`load_tuned_gains`;
:func:`tuned_default_laws` is :func:`controllers.default_laws` with those gains.  The
command line writes ``results/tune/tuned_gains.json`` by default and never replaces an
existing file without ``--overwrite``: the shipped file is produced by
``python -m controllers.tune --out controllers/data/tuned_gains.json --overwrite``.
:func:`tune` and the file record the scenario, seeds, objective, search options, the
search history, the package version and the exact command line, so a run can be redone.

Modules: :mod:`~controllers.tune.space` (the boxes and the tunable laws),
:mod:`~controllers.tune.search` (the grid and Optuna optimisers),
:mod:`~controllers.tune.objective` (the objectives and the best constant current),
:mod:`~controllers.tune.results` (:class:`TuneResult` and the gains file),
:mod:`~controllers.tune.driver` (:func:`tune`) and :mod:`~controllers.tune.cli` (the
command line).  This package's ``__init__`` only re-exports their public names.
"""

from controllers.tune.cli import LAW_OBJECTIVES, build_parser, main
from controllers.tune.driver import default_scenario, tune
from controllers.tune.objective import (
    OBJECTIVES,
    TRAVEL_METRICS,
    TRAVEL_TOLERANCE,
    Baseline,
    find_baseline,
    travel_metric,
)
from controllers.tune.results import (
    DEFAULT_GAINS_PATH,
    TuneResult,
    load_tuned_gains,
    save_tuned_gains,
    tuned_default_laws,
)
from controllers.tune.search import (
    FAILURE_VALUE,
    SEARCH_OPTIONS,
    SEARCHES,
    TRIALS_PER_BATCH,
    SearchResult,
    minimise,
    optuna_minimise,
)
from controllers.tune.space import LAWS, TUNED_LAWS, LawSpec, Variable

__all__ = [
    "DEFAULT_GAINS_PATH", "FAILURE_VALUE", "LAWS", "LAW_OBJECTIVES", "OBJECTIVES",
    "SEARCHES", "SEARCH_OPTIONS", "TRAVEL_METRICS", "TRAVEL_TOLERANCE", "TRIALS_PER_BATCH",
    "TUNED_LAWS", "Baseline", "LawSpec", "SearchResult", "TuneResult", "Variable",
    "build_parser", "default_scenario", "find_baseline", "load_tuned_gains", "main",
    "minimise", "optuna_minimise", "save_tuned_gains", "travel_metric", "tune",
    "tuned_default_laws",
]
