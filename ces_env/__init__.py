"""CES semi-active suspension testbed.

Importing the package registers the Gymnasium environment (idempotent):

* ``gymnasium.make("ces_env/SemiActiveQuarterCar-v0")`` after ``import ces_env``;
* ``gymnasium.make("ces_env:SemiActiveQuarterCar-v0")`` without a prior import.

Torch and stable-baselines3 are not needed to import it (the ``rl`` extra).
"""

from gymnasium.envs.registration import register, registry

from . import _numba_cache

_numba_cache.refresh()  # before any compiled module is imported

__version__ = "0.1.0"

ENV_ID = "ces_env/SemiActiveQuarterCar-v0"
#: The same environment without the namespace, what ``"ces_env:SemiActiveQuarterCar-v0"``
#: resolves to after Gymnasium imports the module.
ENV_ID_PLAIN = "SemiActiveQuarterCar-v0"

for _id in (ENV_ID, ENV_ID_PLAIN):
    if _id not in registry:
        register(
            id=_id,
            entry_point="ces_env.env:SemiActiveQuarterCarEnv",
            vector_entry_point="ces_env.vector_env:SemiActiveQuarterCarVectorEnv",
            disable_env_checker=False,
        )
