"""``ces-train evaluate``: a bundle through the harness against passive and tuned laws,
re-exported from :mod:`controllers.evaluation` and :mod:`controllers.evaluation_text`.

The evaluation protocol (the goal scenarios, the comparison laws, the best constant
current searched on the test roads and on the calibration roads, paired changes with 95 %
BCa intervals, the goal check) lives in :mod:`controllers.evaluation`, its text table and
files in :mod:`controllers.evaluation_text`, where ``ces-bench``'s agent evaluation
section uses them too (the report may not import :mod:`training`:
docs/architecture.md); this module keeps the names ``training.evaluate.X`` that
``ces-train evaluate`` and the benchmarks import.
"""

from controllers.evaluation import (
    CALIBRATED_CONSTANT,
    DEFAULT_COMPARE,
    GOAL_COMFORT_GAIN,
    GOAL_COMFORT_LOWER_BOUND,
    GOAL_ROADS,
    GOAL_TYRE_LOAD_INCREASE,
    REFERENCE_LAW,
    compare_controllers,
    env_config,
    evaluate_baselines,
    evaluate_bundle,
    evaluation_runs,
    goal_check,
    goal_scenarios,
    paired_change,
    scenario_for,
)
from controllers.evaluation_text import (
    format_evaluation,
    interval_text,
    percent_text,
    trained_roads,
    write_evaluation,
)

__all__ = [
    "CALIBRATED_CONSTANT", "DEFAULT_COMPARE", "GOAL_COMFORT_GAIN", "GOAL_COMFORT_LOWER_BOUND",
    "GOAL_ROADS", "GOAL_TYRE_LOAD_INCREASE", "REFERENCE_LAW", "compare_controllers",
    "env_config", "evaluate_baselines", "evaluate_bundle", "evaluation_runs",
    "format_evaluation", "goal_check", "goal_scenarios", "interval_text", "paired_change",
    "percent_text", "scenario_for", "trained_roads", "write_evaluation",
]
