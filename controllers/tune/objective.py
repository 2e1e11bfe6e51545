"""The objectives of the gain tuning and their references, the best constant current.

:class:`Baseline` holds the best constant current on a scenario (found by
:func:`find_baseline` with :func:`controllers.harness.best_constant_current`) and scores
run means with the objectives of :data:`OBJECTIVES` (``comfort``, ``road_holding``,
``balanced``; formulas in the :mod:`controllers.tune` docstring).  Imports the harness.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ces_env.common.validation import lookup
from ces_env.physics.reduction import reduced_valve
from controllers.executors import Executor
from controllers.harness import MetricsTable, Scenario, best_constant_current
from controllers.laws import PassiveConstant
from controllers.tune.search import FAILURE_VALUE

#: Objective names (module docstring).
OBJECTIVES = ("comfort", "road_holding", "balanced")
#: Travel allowance over the best constant current (comfort and balanced objectives).
TRAVEL_TOLERANCE = 0.10
#: Dynamic-travel metric, and the fallback where the metrics table lacks it.
TRAVEL_METRICS = ("travel_dynamic_rms_m", "deflection_rms_m")


def check_objective(name: str) -> str:
    """``name`` if it is one of :data:`OBJECTIVES`; ValueError listing them otherwise.

    Parameters
    ----------
    name : str
        An objective name.

    Returns
    -------
    str
        ``name``.

    Raises
    ------
    ValueError
        Not one of :data:`OBJECTIVES`.
    """
    return lookup("objective", name, OBJECTIVES)


def travel_metric(table: MetricsTable) -> str:
    """The dynamic-travel column of ``table`` (:data:`TRAVEL_METRICS`, first present).

    Parameters
    ----------
    table : MetricsTable
        A harness metrics table.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        The table has none of :data:`TRAVEL_METRICS`.
    """
    cols = table.columns
    for name in TRAVEL_METRICS:
        if name in cols:
            return name
    raise ValueError(f"the metrics table has none of {TRAVEL_METRICS}: {cols}")


def run_means(table: MetricsTable, controller: str, travel: str) -> dict[str, float] | None:
    """Means over seeds of the three metrics; None when any run is not ``ok``.

    Parameters
    ----------
    table : MetricsTable
        A harness metrics table.
    controller : str
        The controller whose rows are averaged.
    travel : str
        The travel column (:func:`travel_metric`).

    Returns
    -------
    dict of str to float or None
        ``awk_rms_m_s2`` [m/s^2], ``tyre_load_rms_ratio`` [-] and ``travel_m`` [m]; None
        when the controller has no rows, a run is not ``ok`` or a mean is not finite.
    """
    rows = table.where(controller=controller)
    if not len(rows) or any(r.get("status") != "ok" for r in rows):
        return None
    out = {"awk_rms_m_s2": rows.value("awk_rms_m_s2"),
           "tyre_load_rms_ratio": rows.value("tyre_load_rms_ratio"),
           "travel_m": rows.value(travel)}
    return out if all(math.isfinite(v) for v in out.values()) else None


@dataclass
class Baseline:
    """The best constant current on one scenario: the references of the objectives.

    Attributes
    ----------
    fidelity : str
        Valve fidelity it was found on.
    travel_metric : str
        The travel column used (:func:`travel_metric`).
    currents_a : list of float
        The candidates [A].
    metrics : list of dict
        Per candidate, the means over seeds of ``awk_rms_m_s2`` [m/s^2],
        ``tyre_load_rms_ratio`` [-] and ``travel_m`` [m] (None where a run failed).
    comfort_current_a, road_holding_current_a : float
        The best constant current for ``awk_rms_m_s2`` (from
        :func:`~controllers.harness.best_constant_current`) and for
        ``tyre_load_rms_ratio`` [A].
    awk_ref_m_s2 : float
        ``a_wk`` of the comfort current [m/s^2] (the objectives' ``a_ref``).
    tyre_ref : float
        Tyre load ratio of the road-holding current [-] (``F_ref``).
    travel_ref_m : float
        Travel of the comfort current [m] (``x_ref``).
    """

    fidelity: str
    travel_metric: str
    currents_a: list[float]
    metrics: list[dict[str, float] | None]
    comfort_current_a: float
    road_holding_current_a: float
    awk_ref_m_s2: float
    tyre_ref: float
    travel_ref_m: float

    def objective(self, name: str, m: Mapping[str, float] | None, *,
                  penalty_weight: float = 10.0, comfort_share: float = 0.5) -> float:
        """Objective ``name`` (:mod:`controllers.tune` docstring) of run means ``m``.

        Parameters
        ----------
        name : {"comfort", "road_holding", "balanced"}
            The objective (:data:`OBJECTIVES`).
        m : mapping of str to float or None
            Run means as :func:`run_means` gives them; None for a failed run.
        penalty_weight : float
            ``P``, the travel penalty's weight [-].
        comfort_share : float
            ``w`` of ``balanced``, the comfort term's share [-].

        Returns
        -------
        float
            [m/s^2] for ``comfort``, dimensionless otherwise; :data:`FAILURE_VALUE` for a
            failed run.

        Raises
        ------
        ValueError
            ``name`` is not one of :data:`OBJECTIVES`.
        """
        check_objective(name)
        if m is None:
            return FAILURE_VALUE
        excess = max(0.0, m["travel_m"] / self.travel_ref_m - (1.0 + TRAVEL_TOLERANCE))
        if name == "road_holding":
            return float(m["tyre_load_rms_ratio"])
        if name == "comfort":
            return float(m["awk_rms_m_s2"] * (1.0 + penalty_weight * excess))
        w = float(comfort_share)
        j = (w * m["awk_rms_m_s2"] / self.awk_ref_m_s2
             + (1.0 - w) * m["tyre_load_rms_ratio"] / self.tyre_ref)
        return float(j * (1.0 + penalty_weight * excess))

    def best_value(self, name: str, **options: float) -> tuple[float, float]:
        """(current [A], objective value) of the best constant current for ``name``.

        Parameters
        ----------
        name : {"comfort", "road_holding", "balanced"}
            The objective.
        **options : float
            ``penalty_weight``, ``comfort_share`` of :meth:`objective` (another key
            raises TypeError).

        Returns
        -------
        (float, float)
            The candidate of :attr:`currents_a` [A] with the lowest objective, and that
            value.
        """
        vals = [self.objective(name, m, **options) for m in self.metrics]
        k = int(np.argmin(vals))
        return self.currents_a[k], vals[k]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return dataclasses.asdict(self)


def find_baseline(scenario: Scenario, seeds: Sequence[int], *,
                  processes: int | None = None,
                  executor: str | Executor | None = None) -> Baseline:
    """The best constant current on ``scenario`` (:class:`Baseline`).

    Parameters
    ----------
    scenario : Scenario
        Where (its fidelity included).
    seeds : sequence of int
        Road realisations.
    processes : int, optional
        As :func:`controllers.harness.evaluate`.
    executor : {"local", "ray"} or Executor, optional
        As :func:`controllers.harness.evaluate`.
    """
    cfg = scenario.make_env().config
    # the candidates best_constant_current uses by default, given so the rows can be named
    currents = [float(i) for i in reduced_valve(cfg.valve, cfg.damper,
                                                cfg.map_cache_dir).currents_a]
    best, table = best_constant_current(scenario, list(seeds), objective="awk_rms_m_s2",
                                        currents_a=currents, processes=processes,
                                        executor=executor)
    travel = travel_metric(table)
    means = [run_means(table, PassiveConstant(c).name, travel) for c in currents]
    if all(m is None for m in means):
        raise RuntimeError(f"no constant current ran on {scenario.name!r}")
    k_c = min(range(len(currents)), key=lambda k: abs(currents[k] - best))
    if means[k_c] is None:
        raise RuntimeError(f"the best constant current {best} A has failed runs")
    rh = [m["tyre_load_rms_ratio"] if m else math.inf for m in means]
    k_r = int(np.argmin(rh))
    return Baseline(scenario.fidelity, travel, currents, means, float(best), currents[k_r],
                    means[k_c]["awk_rms_m_s2"], rh[k_r], means[k_c]["travel_m"])
