"""The seed protocol of ``ces-train``: re-exported from :mod:`controllers.protocol`.

The road-seed ranges (training, validation, training-time test, calibration, reserved
test: the table of :mod:`controllers.protocol`), the bootstrap over independent runs
(:func:`bootstrap_ci`) and the paired interval over roads (:func:`paired_ratio_ci`) live
in :mod:`controllers.protocol`, where ``ces-bench``'s agent evaluation section uses them
too (the report may not import :mod:`training`: docs/architecture.md); this module keeps
the names ``training.protocol.X`` that ``ces-train`` and its users import.
"""

from controllers.protocol import (
    CALIBRATION_SEED_BASE,
    DEFAULT_TEST_ROADS,
    MAX_ENVS,
    MAX_RUN_SEED,
    RESERVED_TEST_SEED_BASE,
    SEED_RANGE_SIZE,
    TEST_SEED_BASE,
    TEST_SEEDS,
    TRAIN_ROAD_SEED_BASE,
    VALIDATION_SEED_BASE,
    VALIDATION_SEEDS,
    bootstrap_ci,
    calibration_seeds,
    held_out_seeds,
    paired_ratio_ci,
    reserved_test_seeds,
    training_road_seed,
    validation_seeds,
)

__all__ = [
    "CALIBRATION_SEED_BASE", "DEFAULT_TEST_ROADS", "MAX_ENVS", "MAX_RUN_SEED",
    "RESERVED_TEST_SEED_BASE", "SEED_RANGE_SIZE", "TEST_SEEDS", "TEST_SEED_BASE",
    "TRAIN_ROAD_SEED_BASE", "VALIDATION_SEEDS", "VALIDATION_SEED_BASE", "bootstrap_ci",
    "calibration_seeds", "held_out_seeds", "paired_ratio_ci", "reserved_test_seeds",
    "training_road_seed", "validation_seeds",
]
