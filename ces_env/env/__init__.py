"""The Gymnasium environment shell around the physics core.

``config`` (what the env is asked to be), ``batch`` (N cars stepped by the compiled
physics and the compiled sensor/reward shell), ``shell`` (compiled sensors, ISO 2631 Wk
filter, reward, termination), ``single`` and ``vector`` (the Gymnasium envs), ``sb3`` (a
stable-baselines3 ``VecEnv``), ``presets`` (RL task presets), ``randomization``
(per-car parameter draws) and ``render``.  It contains no physics: it imports
:mod:`ces_env.physics`, :mod:`ces_env.roads`, :mod:`ces_env.metrics` and
:mod:`ces_env.common`.
"""

from ces_env.env.single import SemiActiveQuarterCarEnv
from ces_env.env.vector import SemiActiveQuarterCarVectorEnv

__all__ = ["SemiActiveQuarterCarEnv", "SemiActiveQuarterCarVectorEnv"]
