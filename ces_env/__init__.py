"""CES semi-active suspension testbed.

Importing the package registers the Gymnasium environment (idempotent):

* ``gymnasium.make("ces_env/SemiActiveQuarterCar-v0")`` after ``import ces_env``;
* ``gymnasium.make("ces_env:SemiActiveQuarterCar-v0")`` without a prior import;
* the RL task presets ``ces_env/SemiActiveQuarterCar-{Comfort,RoadHolding,Balanced}-v0``
  (:mod:`ces_env.env.presets`: ``map`` fidelity, 5 ms, 5 s, reward per second normalised so
  that passive softest scores about -1 per second).

Torch and stable-baselines3 are not needed to import it (the ``rl`` extra).
"""

from gymnasium.envs.registration import register, registry

from ces_env.common import numba_cache as _numba_cache

_numba_cache.refresh()  # before any compiled module is imported

__version__ = "0.1.0"

ENV_ID = "ces_env/SemiActiveQuarterCar-v0"
#: The same environment without the namespace, what ``"ces_env:SemiActiveQuarterCar-v0"``
#: resolves to after Gymnasium imports the module.
ENV_ID_PLAIN = "SemiActiveQuarterCar-v0"

#: The RL task presets (:mod:`ces_env.env.presets`): task name -> registered id.
TASK_IDS: dict[str, str] = {t: f"ces_env/SemiActiveQuarterCar-{t}-v0"
                            for t in ("Comfort", "RoadHolding", "Balanced")}

for _id in (ENV_ID, ENV_ID_PLAIN):
    if _id not in registry:
        register(
            id=_id,
            entry_point="ces_env.env.single:SemiActiveQuarterCarEnv",
            vector_entry_point="ces_env.env.vector:SemiActiveQuarterCarVectorEnv",
            disable_env_checker=False,
        )
for _task, _id in TASK_IDS.items():
    for _tid in (_id, _id.split("/", 1)[1]):
        if _tid not in registry:
            register(
                id=_tid,
                entry_point="ces_env.env.presets:make_task_env",
                vector_entry_point="ces_env.env.presets:make_task_vector_env",
                kwargs={"task": _task},
                disable_env_checker=False,
            )
