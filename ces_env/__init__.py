"""CES semi-active suspension testbed.

Importing the package registers the Gymnasium environments (idempotent), one namespaced
id each:

* ``gymnasium.make("ces_env/SemiActiveQuarterCar-v1")`` after ``import ces_env``;
* ``gymnasium.make("ces_env:ces_env/SemiActiveQuarterCar-v1")`` without a prior import
  (Gymnasium imports the module named before the colon);
* the RL task presets ``ces_env/SemiActiveQuarterCar-{Comfort,RoadHolding,Balanced}-v1``
  (:mod:`ces_env.env.presets`: ``map`` fidelity, 5 ms, 5 s, reward per second normalised so
  that passive softest scores about -1 per second);
* the full car ``ces_env/SemiActiveFullCar-v1`` (:data:`FULL_CAR_ENV_ID`,
  :mod:`ces_env.env.full_car`: four CES corners, one current each, production sensors).

The version suffix is bumped whenever the behaviour (dynamics, reward, observation,
defaults) changes (``docs/changelog.md``).  The quarter car's ``-v0`` ids, namespaced and
bare, and the full car's ``-v0`` are deprecated aliases (:data:`DEPRECATED_IDS`): they
make the current environment and warn (``FutureWarning``) once per process, naming the id
to use.

Torch and stable-baselines3 are not needed to import it (the ``rl`` extra).
"""

from gymnasium.envs.registration import register, registry

from ces_env.common import numba_cache as _numba_cache

_numba_cache.refresh()  # before any compiled module is imported


def _package_version() -> str:
    """The installed distribution's version; a source checkout's ``pyproject.toml``
    when ``ces-env`` is not installed; ``"0+unknown"`` when neither is there."""
    import importlib.metadata
    from pathlib import Path

    try:
        return importlib.metadata.version("ces-env")
    except importlib.metadata.PackageNotFoundError:
        pass
    import tomllib

    try:
        with open(Path(__file__).resolve().parents[1] / "pyproject.toml", "rb") as f:
            project = tomllib.load(f).get("project", {})
        if project.get("name") == "ces-env":
            return str(project["version"])
    except (OSError, tomllib.TOMLDecodeError, KeyError):
        pass
    return "0+unknown"


__version__ = _package_version()

ENV_ID = "ces_env/SemiActiveQuarterCar-v1"
#: The full car with four CES corners (issue 25), its own version line (v1: the
#: partitioned coupling, docs/changelog.md).
FULL_CAR_ENV_ID = "ces_env/SemiActiveFullCar-v1"

#: The RL task presets (:mod:`ces_env.env.presets`): task name -> registered id.
TASK_IDS: dict[str, str] = {t: f"ces_env/SemiActiveQuarterCar-{t}-v1"
                            for t in ("Comfort", "RoadHolding", "Balanced")}

#: Deprecated id -> the id to use.  The ``-v0`` ids (namespaced, and the bare duplicates
#: that were registered beside them) name no behaviour of their own (it changed under
#: them, docs/changelog.md): each makes the current environment, with a FutureWarning.
DEPRECATED_IDS: dict[str, str] = {
    old: new
    for new in (ENV_ID, *TASK_IDS.values())
    for old in (new.removesuffix("-v1") + "-v0",
                new.split("/", 1)[1].removesuffix("-v1") + "-v0")
}
# the full car's v0 (monolithic integration by default: FullCarConfig(coupling=
# "monolithic") gives its dynamics back)
DEPRECATED_IDS[FULL_CAR_ENV_ID.removesuffix("-v1") + "-v0"] = FULL_CAR_ENV_ID


def current_id(env_id: str) -> str:
    """The id to use for ``env_id``: itself, or what a deprecated id stands for.

    Parameters
    ----------
    env_id : str
        An env id, optionally ``ces_env:``-prefixed (Gymnasium's import form).

    Returns
    -------
    str
        ``env_id`` (without the prefix) when it is current or not this package's,
        else its :data:`DEPRECATED_IDS` entry.  Warns nothing: the alias's ``make`` does.
    """
    bare = env_id.removeprefix("ces_env:")
    return DEPRECATED_IDS.get(bare, bare)


if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="ces_env.env.single:SemiActiveQuarterCarEnv",
        vector_entry_point="ces_env.env.vector:SemiActiveQuarterCarVectorEnv",
        disable_env_checker=False,
    )
if FULL_CAR_ENV_ID not in registry:
    register(
        id=FULL_CAR_ENV_ID,
        entry_point="ces_env.env.full_car:SemiActiveFullCarEnv",
        vector_entry_point="ces_env.env.full_car:SemiActiveFullCarVectorEnv",
        disable_env_checker=False,
    )
for _task, _id in TASK_IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="ces_env.env.presets:make_task_env",
            vector_entry_point="ces_env.env.presets:make_task_vector_env",
            kwargs={"task": _task},
            disable_env_checker=False,
        )
for _old in DEPRECATED_IDS:
    if _old not in registry:
        register(
            id=_old,
            entry_point="ces_env.env.presets:make_deprecated_env",
            vector_entry_point="ces_env.env.presets:make_deprecated_vector_env",
            kwargs={"deprecated_id": _old},
            disable_env_checker=False,
        )
