"""Training inputs (issue 22.7): hyperparameter values and ``ces-train`` options are refused
with the key and the allowed range before any training starts, whether they come from the
file or from ``--set``."""

from __future__ import annotations

import re

import pytest

pytest.importorskip("stable_baselines3")

from training.hyperparams import (  # noqa: E402
    HyperparamError,
    default_hyperparams_path,
    load_hyperparams,
)

COMFORT = "ces_env/SemiActiveQuarterCar-Comfort-v1"


@pytest.mark.parametrize("algo, item, expected", [
    # the cases
    ("sac", "gamma=1.5", r"gamma = 1\.5 is outside the allowed range \[0\.0, 1\.0\]"),
    ("ppo", "gamma=-1", r"gamma = -1 is outside the allowed range \[0\.0, 1\.0\]"),
    ("sac", "policy_kwargs.net_arch=[0]",
     r"policy_kwargs\.net_arch\[0\] = 0 is outside the allowed range \[1, 65536\]"),
    ("sac", "buffer_size=0", r"buffer_size = 0 is outside the allowed range \[1, 100000000\]"),
    ("sac", "buffer_size=1e12", r"buffer_size = 1000000000000 is outside the allowed range"),
    ("sac", "frame_stack=0", r"frame_stack = 0 is outside the allowed range \[1, 1000\]"),
    ("td3", "noise_std=true", r"noise_std = True is not a real number"),
    ("sac", "learning_rate=.inf", r"learning_rate = inf must be finite"),
    # the other arguments, in the same spirit
    ("ppo", "gae_lambda=1.01", r"gae_lambda = 1\.01 is outside the allowed range \[0\.0, 1\.0\]"),
    ("ppo", "clip_range=0", r"clip_range = 0 is outside the allowed range \(0\.0, inf\)"),
    ("ppo", "clip_range=lin_-0.2", r"clip_range \(the schedule's start\) = -0\.2"),
    ("ppo", "batch_size=8192", r"batch_size = 8192 is outside the allowed range \[2, 4096\]: "
                               r"at most the rollout, n_steps x n_envs = 1024 x 4"),
    ("ppo", "batch_size=1", r"batch_size = 1 is outside the allowed range \[2, 4096\]"),
    ("ppo", "n_epochs=0", r"n_epochs = 0 is outside the allowed range \[1, 10000\]"),
    ("ppo", "ent_coef=-0.01", r"ent_coef = -0\.01 is outside the allowed range \[0\.0, inf\)"),
    ("ppo", "ent_coef=auto", r"ent_coef = 'auto' is not a real number"),
    ("ppo", "max_grad_norm=0", r"max_grad_norm = 0 is outside the allowed range \(0\.0, inf\)"),
    ("ppo", "n_steps=2.5", r"n_steps = 2\.5 is not an integer"),
    ("ppo", "normalize.gamma=2", r"normalize\.gamma = 2 is outside the allowed range"),
    ("ppo", "normalize.clip_obs=-1", r"normalize\.clip_obs = -1 is outside"),
    ("ppo", "normalize.norm_obs=1", r"normalize\.norm_obs = 1 must be True or False"),
    ("sac", "tau=0", r"tau = 0 is outside the allowed range \(0\.0, 1\.0\]"),
    ("sac", "tau=1.5", r"tau = 1\.5 is outside the allowed range \(0\.0, 1\.0\]"),
    ("sac", "learning_starts=-1", r"learning_starts = -1 is outside the allowed range \[0, "),
    ("sac", "train_freq=0", r"train_freq = 0 is outside the allowed range \[1, "),
    ("sac", "train_freq=[4, epoch]", r"train_freq = \[4, 'epoch'\]: must be an integer >= 1 "
                                     r"or \[n, 'step' \| 'episode'\]"),
    ("sac", "gradient_steps=0", r"gradient_steps = 0 is outside .*\(or -1: as many as"),
    ("sac", "batch_size=0", r"batch_size = 0 is outside the allowed range \[1, "),
    ("sac", "ent_coef=auto_0", r"ent_coef \(the initial value of 'auto_0'\) = 0\.0"),
    ("sac", "ent_coef=-1", r"ent_coef = -1 is outside the allowed range \[0\.0, inf\)"),
    ("sac", "ent_coef=manual", r"ent_coef = 'manual': must be a number >= 0, 'auto'"),
    ("sac", "learning_rate=0", r"learning_rate = 0 is outside the allowed range \(0\.0, inf\)"),
    ("sac", "learning_rate=lin_x", r"learning_rate = 'lin_x': a schedule must be 'lin_<value>'"),
    ("sac", "n_envs=0", r"n_envs = 0 is outside the allowed range \[1, "),
    ("sac", "n_timesteps=-5", r"n_timesteps = -5 is outside the allowed range \[1, "),
    ("sac", "use_sde=1", r"use_sde = 1 must be True or False"),
    ("sac", "noise_std=0.2", r"noise_std = 0\.2 without noise_type has no effect"),
    ("td3", "policy_delay=0", r"policy_delay = 0 is outside the allowed range \[1, "),
    ("td3", "target_policy_noise=-0.1", r"target_policy_noise = -0\.1 is outside"),
    ("td3", "policy_kwargs.n_critics=0", r"policy_kwargs\.n_critics = 0 is outside"),
    ("tqc", "top_quantiles_to_drop_per_net=-1", r"top_quantiles_to_drop_per_net = -1"),
    ("tqc", "policy_kwargs.n_quantiles=0", r"policy_kwargs\.n_quantiles = 0 is outside"),
    ("ppo_lstm", "policy_kwargs.lstm_hidden_size=0",
     r"policy_kwargs\.lstm_hidden_size = 0 is outside"),
    ("ppo_lstm", "policy_kwargs.net_arch={pi: [64, -1]}",
     r"policy_kwargs\.net_arch\.pi\[1\] = -1 is outside"),
    ("ppo_lstm", "policy_kwargs.net_arch=64", r"policy_kwargs\.net_arch = 64: must be a list"),
])
def test_bad_values_are_refused_with_the_set_item_and_the_range(algo, item, expected):
    """Today each of these trained (or failed deep in torch, or after the run directory
    was written); now the message names the ``--set`` item first (issue 23: the option is
    to blame, not the default file it overrode), then the key, the allowed range and the
    file and env id it overrode."""
    extra = ["noise_type=normal"] if item.startswith("noise_std=true") else []
    with pytest.raises(HyperparamError) as info:
        load_hyperparams(algo, COMFORT, overrides=[*extra, item])
    msg = str(info.value)
    assert msg.startswith(f"--set {item}: "), msg
    assert msg.endswith(f" (overriding {default_hyperparams_path(algo)} [{COMFORT}])"), msg
    assert re.search(expected, msg), msg


def test_bad_values_in_a_file_name_the_file(tmp_path):
    path = tmp_path / "ppo.yml"
    path.write_text(f"{COMFORT}:\n  n_timesteps: 1000\n  gamma: 1.5\n")
    with pytest.raises(HyperparamError, match=rf"^{path} \[{COMFORT}\]: gamma = 1\.5 is "
                                              r"outside the allowed range \[0\.0, 1\.0\]$"):
        load_hyperparams("ppo", COMFORT, path)
    path.write_text(f"{COMFORT}:\n  n_timesteps: 1000\n  frame_stack: 0\n")
    with pytest.raises(HyperparamError, match="frame_stack = 0 is outside"):
        load_hyperparams("ppo", COMFORT, path)


def test_edge_values_are_accepted_and_integers_kept_as_integers():
    hp = load_hyperparams("sac", COMFORT, overrides=[
        "gamma=0", "tau=1", "learning_starts=0", "gradient_steps=-1", "buffer_size=1e6",
        "train_freq=[2, episode]", "policy_kwargs.net_arch=[]", "ent_coef=auto_0.5",
        "learning_rate=lin_1e-3", "noise_type=normal", "noise_std=0", "frame_stack=1"])
    kw = hp.algo_kwargs
    assert kw["buffer_size"] == 1_000_000 and type(kw["buffer_size"]) is int
    assert kw["train_freq"] == (2, "episode") and kw["gradient_steps"] == -1
    assert kw["policy_kwargs"]["net_arch"] == [] and hp.noise == ("normal", 0.0)
    hp = load_hyperparams("ppo", COMFORT, overrides=[
        "gamma=1", "gae_lambda=0", "batch_size=4096", "ent_coef=0", "target_kl=null",
        "clip_range_vf=null", "normalize.gamma=0.9", "policy_kwargs.net_arch={pi: [8], "
                                                    "vf: [8, 8]}"])
    assert hp.algo_kwargs["batch_size"] == 4096 and hp.normalize["gamma"] == 0.9
    hp = load_hyperparams("ppo", COMFORT, overrides=["normalize_advantage=false",
                                                     "batch_size=1"])
    assert hp.algo_kwargs["batch_size"] == 1


@pytest.mark.parametrize("args, expected", [
    (["--seeds", "0"], r"argument --seeds: 0 is outside the allowed range \[1, 1000\]"),
    (["--seeds", "two"], r"argument --seeds: 'two' is not an integer"),
    (["--total-steps", "0"], r"argument --total-steps: 0 is outside the allowed range \[1, inf\]"),
    (["--first-seed", "-1"], r"argument --first-seed: -1 is outside the allowed range \[0, 999\]"),
    (["--eval-freq", "-1"], r"argument --eval-freq: -1 is outside the allowed range \[0, inf\]"),
    (["--checkpoint-freq", "-5"], r"argument --checkpoint-freq: -5 is outside"),
    (["--eval-episodes", "0"], r"argument --eval-episodes: 0 is outside"),
    (["--torch-threads", "0"], r"argument --torch-threads: 0 is outside"),
])
def test_cli_refuses_bad_counts_at_parse_time(tmp_path, capsys, args, expected):
    """``--seeds 0`` trained one run (``seeds or 1``); the others failed later or deep."""
    from training.cli import main

    out = tmp_path / "run"
    with pytest.raises(SystemExit) as info:
        main(["train", "--algo", "ppo", "--out", str(out), "--no-progress", *args])
    assert info.value.code == 2
    assert re.search(expected, capsys.readouterr().err)
    assert not out.exists()


def test_cli_refuses_bad_hyperparameters_before_writing_anything(tmp_path, capsys):
    from training.cli import main

    out = tmp_path / "run"
    rc = main(["train", "--algo", "sac", "--set", "gamma=1.5", "--total-steps", "10",
               "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "ces-train: --set gamma=1.5: gamma = 1.5 is outside the allowed range" in err
    assert not out.exists()
