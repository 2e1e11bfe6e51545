"""Issue 23: Gymnasium hygiene of the registration and the vector env's ``infos``.

One namespaced ``-v1`` id per environment; the ``-v0`` ids (namespaced and the bare
duplicates) are deprecated aliases that make the same environment with a FutureWarning;
the batched environment's ``infos`` carry the ``_key`` masks of ``SyncVectorEnv``.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import ces_env
from ces_env.env import presets

#: Gymnasium's own "out of date" note on a -v0 id (beside ours, a FutureWarning).
pytestmark = pytest.mark.filterwarnings("ignore:.*is out of date:DeprecationWarning")
KW = {"fidelity": "linear", "episode_duration_s": 0.05}


def test_one_namespaced_id_per_environment_and_deprecated_aliases_only_beside():
    ours = {i for i in gym.registry if "QuarterCar" in i or "FullCar" in i}
    quarter = {ces_env.ENV_ID, *ces_env.TASK_IDS.values()}
    current = quarter | {ces_env.FULL_CAR_ENV_ID}
    assert all(i.startswith("ces_env/") and i.endswith("-v1") for i in current)
    assert ours == current | set(ces_env.DEPRECATED_IDS)
    # the quarter car's namespaced and bare -v0, the full car's namespaced -v0 (it never
    # had a bare id)
    assert len(ces_env.DEPRECATED_IDS) == 2 * len(quarter) + 1
    assert ces_env.DEPRECATED_IDS["ces_env/SemiActiveFullCar-v0"] == ces_env.FULL_CAR_ENV_ID
    for old, new in ces_env.DEPRECATED_IDS.items():
        assert old.endswith("-v0") and new in current
        assert new.split("/", 1)[1].removesuffix("-v1") == \
            old.split("/")[-1].removesuffix("-v0")
        assert gym.spec(old).entry_point == "ces_env.env.presets:make_deprecated_env"


@pytest.mark.parametrize("old", sorted(ces_env.DEPRECATED_IDS))
def test_a_deprecated_id_makes_the_current_environment_and_warns(old, monkeypatch):
    new = ces_env.DEPRECATED_IDS[old]
    monkeypatch.setattr(presets, "_WARNED", set())
    with pytest.warns(FutureWarning, match=f"'{old}' is deprecated: use '{new}'"):
        env = gym.make(old, **KW)
    ref = gym.make(new, **KW)
    assert env.unwrapped.config == ref.unwrapped.config
    assert type(env.unwrapped) is type(ref.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FutureWarning)  # once per process
        gym.make(old, **KW)
    assert ces_env.current_id(old) == ces_env.current_id("ces_env:" + old) == new
    assert ces_env.current_id(new) == new
    if "-v0" in old and any(t in old for t in ces_env.TASK_IDS):
        assert presets.task_preset(old) is presets.task_preset(new)


def test_a_deprecated_id_makes_the_vector_environment_too(monkeypatch):
    monkeypatch.setattr(presets, "_WARNED", set())
    old = "ces_env/SemiActiveQuarterCar-Balanced-v0"
    with pytest.warns(FutureWarning, match="SemiActiveQuarterCar-Balanced-v1"):
        venv = gym.make_vec(old, num_envs=2, vectorization_mode="vector_entry_point", **KW)
    ref = gym.make_vec(ces_env.TASK_IDS["Balanced"], num_envs=2,
                       vectorization_mode="vector_entry_point", **KW)
    assert venv.unwrapped.config == ref.unwrapped.config
    assert venv.unwrapped.config.reward.comfort_weight == 0.475  # the preset, not the default


def test_the_current_ids_do_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for env_id in (ces_env.ENV_ID, *ces_env.TASK_IDS.values()):
            gym.make(env_id, **KW)


def _mask_structure(infos, keys):
    return {k: (infos[f"_{k}"].dtype, infos[f"_{k}"].tolist(), infos[k].shape[0],
                infos[k].dtype.kind) for k in keys}


def test_vector_infos_carry_the_masks_of_sync_vector_env():
    """The batched env's ``infos`` against ``SyncVectorEnv`` over the single env: the same
    keys (except the nested ``rewards``, flat here), each with its ``_key`` mask of the
    same dtype and value, at a reset, a step and a masked reset."""
    n = 3
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(ces_env.ENV_ID, **KW)] * n)
    ours = gym.make_vec(ces_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        **KW)
    _, s_info = sync.reset(seed=0)
    _, o_info = ours.reset(seed=0)
    s_keys = {k for k in s_info if not k.startswith("_")}
    o_keys = {k for k in o_info if not k.startswith("_")}
    shared = s_keys & o_keys
    assert s_keys - o_keys == {"rewards"}
    assert o_keys - s_keys == {f"reward_{t}" for t in
                               ("comfort", "road_holding", "travel", "end_stop", "effort")}
    assert set(o_info) == o_keys | {f"_{k}" for k in o_keys}  # every key has its mask
    assert _mask_structure(o_info, shared) == _mask_structure(s_info, shared)
    actions = np.zeros((n, 1), np.float32)
    s_info = sync.step(actions)[4]
    o_info = ours.step(actions)[4]
    assert set(o_info) == o_keys | {f"_{k}" for k in o_keys}
    assert _mask_structure(o_info, shared) == _mask_structure(s_info, shared)
    assert all(o_info[f"_{k}"].all() for k in o_keys)
    mask = np.array([True, False, True])
    _, s_info = sync.reset(seed=1, options={"reset_mask": mask})
    _, o_info = ours.reset(seed=1, options={"reset_mask": mask})
    assert _mask_structure(o_info, shared) == _mask_structure(s_info, shared)
    assert o_info["_time_s"].tolist() == mask.tolist()
    np.testing.assert_array_equal(o_info["time_s"][mask], s_info["time_s"][mask])
