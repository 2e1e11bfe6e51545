"""Damaged and foreign bundle and run files (issue 22.6): each refused with a ValueError
that names the file and what is wrong; a resume passes over a damaged newest checkpoint
for the last intact one and says so; a refused or failed run leaves nothing that blocks
the corrected command."""

from __future__ import annotations

import io
import json
import pickle
import re
import shutil
import zipfile

import pytest

pytest.importorskip("stable_baselines3")

COMFORT = "ces_env/SemiActiveQuarterCar-Comfort-v1"
TINY = ["env_kwargs.episode_duration_s=2.5", "n_steps=64", "batch_size=32", "n_epochs=1",
        "n_envs=1", "env_wrapper=null", "policy_kwargs.net_arch=[8]"]


def _options():
    from training.run import RunOptions

    return RunOptions(eval_freq=64, n_eval_episodes=1, n_test_episodes=1, checkpoint_freq=64,
                      keep_checkpoints=2, progress=False, tensorboard=False)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A PPO run of 128 steps (one 8-unit layer, normalised observations), checkpoints at
    64 and 128."""
    from training.hyperparams import load_hyperparams
    from training.run import train_run

    out = tmp_path_factory.mktemp("ppo") / "seed_0"
    train_run(load_hyperparams("ppo", COMFORT, overrides=TINY), out, 0, 128, _options())
    return out


@pytest.fixture
def run_copy(tiny_run, tmp_path):
    dst = tmp_path / "seed_0"
    shutil.copytree(tiny_run, dst)
    return dst


def _truncate(p):
    p.write_bytes(p.read_bytes()[: max(1, p.stat().st_size // 2)])


def _garbage(p):
    p.write_bytes(b"\x00\xffnot what it should be\x13\x37" * 20)


def _other_pickle(p):
    p.write_bytes(pickle.dumps({"obs_rms": [1, 2, 3]}))


def _foreign_zip(p):
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("readme.txt", "a zip, not a model")


def _wrong_shape(field, value):
    def corrupt(p):
        data = json.loads(p.read_text())
        node = data
        *parents, leaf = field.split(".")
        for k in parents:
            node = node[k]
        node[leaf] = value
        p.write_text(json.dumps(data))
    return corrupt


@pytest.mark.parametrize("name, corrupt, expected", [
    ("agent.json", _truncate, "not valid JSON"),
    ("agent.json", _garbage, "not UTF-8"),
    ("agent.json", lambda p: p.write_text("[1, 2]"), "a JSON list, not an object"),
    ("agent.json", _wrong_shape("observation", [1]), r"observation = \[1\] must be a mapping"),
    ("agent.json", _wrong_shape("observation.frame_stack", "2"),
     "observation.frame_stack = '2' is not an integer"),
    ("agent.json", _wrong_shape("env.control_period_s", None), "env.control_period_s = None"),
    ("agent.json", _wrong_shape("algo", "DQN"), "algo = 'DQN' is not one of"),
    ("agent.json", _wrong_shape("format_version", "one"), "format_version = 'one'"),
    # a truncated model may still end in the directory of one of its inner zips (torch's)
    ("model.zip", _truncate, "not a complete zip file|not a stable-baselines3 model"),
    ("model.zip", _garbage, "not a complete zip file"),
    ("model.zip", _foreign_zip, "not a stable-baselines3 model"),
    ("vecnormalize.pkl", _truncate, "truncated"),
    ("vecnormalize.pkl", _garbage, "not a pickle"),
    ("vecnormalize.pkl", _other_pickle, "holds a builtins.dict, not the VecNormalize"),
])
def test_damaged_bundle_files_are_named(run_copy, name, corrupt, expected):
    """They gave ``KeyError``, ``AttributeError``, ``UnpicklingError``, ``BadZipFile`` or
    ``UnicodeDecodeError`` from deep inside."""
    from controllers.agent import load_agent, load_bundle

    corrupt(run_copy / name)
    with pytest.raises(ValueError) as info:
        load_bundle(run_copy)
    msg = str(info.value)
    assert str(run_copy / name) in msg and re.search(expected, msg), msg
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        load_agent(run_copy)


def test_a_foreign_but_valid_normaliser_and_model_are_refused(run_copy, tmp_path):
    """Files of another agent (another observation size) load but play nonsense."""
    import numpy as np
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    from controllers.agent import load_bundle

    vn = pickle.loads((run_copy / "vecnormalize.pkl").read_bytes())
    vn.obs_rms = RunningMeanStd(shape=(3,))
    vn.obs_rms.mean = np.zeros(3)
    vn.venv, vn.class_attributes, vn.returns = None, {}, np.zeros(1)  # to pickle it again
    (run_copy / "vecnormalize.pkl").write_bytes(pickle.dumps(vn))
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl: statistics of observations of "
                                         r"shape \(3,\), the model takes 5"):
        load_bundle(run_copy)
    shutil.copy(run_copy / "final" / "vecnormalize.pkl", run_copy / "vecnormalize.pkl")
    m = json.loads((run_copy / "agent.json").read_text())
    m["observation"]["frame_stack"] = 2
    (run_copy / "agent.json").write_text(json.dumps(m))
    with pytest.raises(ValueError, match=r"model\.zip: the model takes observations of shape "
                                         r"\(5,\), the manifest agent\.json says 5 inputs x "
                                         r"frame stack 2"):
        load_bundle(run_copy)


@pytest.mark.parametrize("corrupt, expected", [
    (_truncate, "not valid JSON"),
    (lambda p: p.write_text('"a string"'), "a JSON str, not an object"),
    (_wrong_shape("options", {"eval_freq": 1, "colour": "red"}), "colour"),
    (_wrong_shape("seed", "zero"), "seed = 'zero' is not an integer"),
    (_wrong_shape("algo", "dqn"), "algo = 'dqn' is not one of"),
])
def test_damaged_run_config_is_named_and_left_unchanged(run_copy, corrupt, expected):
    from training.run import resume_run

    p = run_copy / "run_config.json"
    corrupt(p)
    before = p.read_bytes()
    with pytest.raises(ValueError) as info:
        resume_run(run_copy, 192, stream=io.StringIO())
    assert str(p) in str(info.value) and expected in str(info.value), str(info.value)
    assert p.read_bytes() == before


@pytest.mark.parametrize("name, corrupt, expected", [
    ("state.json", _truncate, "state.json: not a ces-train checkpoint state"),
    ("state.json", _wrong_shape("curve", 3), "state.json: curve = 3"),
    ("state.json", _wrong_shape("timesteps", -5), "state.json: timesteps = -5"),
    ("model.zip", _truncate, "model.zip: not a (complete zip file|stable-baselines3 model)"),
    ("vecnormalize.pkl", _truncate, "vecnormalize.pkl: truncated"),
    ("vecnormalize.pkl", lambda p: p.unlink(), "vecnormalize.pkl: missing"),
])
def test_resume_passes_over_a_damaged_newest_checkpoint_and_says_so(run_copy, name, corrupt,
                                                                    expected):
    from training.run import resume_run
    from training.run.single import checkpoint_problem, intact_checkpoint

    cks = sorted((run_copy / "checkpoints").glob("step_*"))
    assert [c.name for c in cks] == ["step_0000000064", "step_0000000128"]
    corrupt(cks[1] / name)
    assert re.search(expected, checkpoint_problem(cks[1], normalised=True))
    assert intact_checkpoint(run_copy, normalised=True)[0] == cks[0]
    with pytest.raises(ValueError, match=expected):  # asked for by name
        resume_run(cks[1], 192, stream=io.StringIO())
    if name != "state.json" or corrupt is not _truncate:
        return  # one full resume is enough (a few seconds)
    buf = io.StringIO()
    m = resume_run(run_copy, 192, stream=buf)
    assert (f"checkpoint step_0000000128 is damaged ({cks[1] / name}: not a ces-train "
            "checkpoint state (not valid JSON") in buf.getvalue()
    assert "resuming from the last intact one, step_0000000064" in buf.getvalue()
    assert m["training"]["resumed"][-1]["at_step"] == 64
    assert m["training"]["steps_done"] == 192


def test_every_checkpoint_damaged_is_refused_naming_each(run_copy):
    from training.run import resume_run

    for ck in (run_copy / "checkpoints").glob("step_*"):
        _truncate(ck / "model.zip")
    before = (run_copy / "run_config.json").read_bytes()
    with pytest.raises(ValueError, match=r"no intact checkpoint to resume from: .*"
                                         r"step_0000000128/model\.zip: not a .*"
                                         r"step_0000000064/model\.zip: not a .*--overwrite"):
        resume_run(run_copy, 192, stream=io.StringIO())
    assert (run_copy / "run_config.json").read_bytes() == before


def test_a_refused_resume_writes_nothing(run_copy):
    from training.run import resume_run

    before = (run_copy / "run_config.json").read_bytes()
    with pytest.raises(ValueError, match="pass a larger total_steps"):
        resume_run(run_copy, 100, stream=io.StringIO())
    assert (run_copy / "run_config.json").read_bytes() == before


def test_a_refused_or_failed_run_leaves_nothing_that_blocks_the_next(tmp_path, caplog):
    """A run refused by the algorithm (after the run directory was written) left
    ``run_config.json`` behind, and the corrected command was refused: 'exists and is not
    empty: pass --overwrite'."""
    from training.hyperparams import HyperparamError, load_hyperparams
    from training.run import train_run
    from training.run.single import _check_out

    out = tmp_path / "seed_0"
    hp = load_hyperparams("ppo", COMFORT, overrides=[*TINY, "policy_kwargs.bogus=1"])
    with pytest.raises(HyperparamError, match="PPO refused the hyperparameters"):
        train_run(hp, out, 0, 64, _options())
    assert not out.exists()
    out.mkdir()  # an empty directory of the user's is kept, emptied
    with pytest.raises(HyperparamError):
        train_run(hp, out, 0, 64, _options())
    assert out.is_dir() and not any(out.iterdir())
    # what a run that failed before its first checkpoint leaves: replaced, with a warning
    (out / "run_config.json").write_text("{}")
    (out / "learning_curve.csv").write_text("timesteps\n")
    (out / "checkpoints" / "step_0000000064").mkdir(parents=True)  # damaged: no state
    _check_out(out, overwrite=False)
    assert out.is_dir() and not any(out.iterdir())
    assert "no intact checkpoint (nothing to resume): replacing it" in caplog.text
    # a finished run is still kept
    (out / "run_config.json").write_text("{}")
    (out / "agent.json").write_text("{}")
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        _check_out(out, overwrite=False)
