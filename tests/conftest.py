"""Shared fixtures: compile-once models and a private cache directory for valve maps."""

import numpy as np
import pytest

from ces_env.physics.reduction import steady_map
from ces_env.physics.valve import ValveModel, ValveParams


@pytest.fixture(scope="session")
def valve() -> ValveModel:
    """The default (coupled) valve; the first call compiles the numba code (cached)."""
    m = ValveModel()
    m.simulate(np.full(2, 1.0), 1e-4)
    return m


@pytest.fixture(scope="session")
def default_map(tmp_path_factory):
    """Steady p(Q, i) map of the default valve, made once per session in a temp cache."""
    return steady_map(ValveParams(), cache_dir=tmp_path_factory.mktemp("maps"))
