"""RL training of damping controllers (issue 10): ``ces-train`` and agent bundles.

* :mod:`training.hyperparams`: rl-zoo3-format hyperparameter files, validated
  (``training/hyperparams/{sac,td3,ppo,tqc,ppo_lstm}.yml``; TQC and RecurrentPPO from
  sb3-contrib);
* :mod:`training.envs`: the training vector envs (``dummy`` or ``batched``), crash
  isolation, road randomisation (:class:`training.envs.RoadRandomization`) and the
  training-time evaluation;
* :mod:`training.run`: one run (VecNormalize, validation on held-out roads, best model,
  checkpoints, resume, TensorBoard when installed) and the seed protocol;
* :mod:`training.protocol`: training, validation and test road seeds; bootstrap
  intervals over runs;
* :mod:`training.evaluate`: a bundle through the harness against passive and tuned laws;
* :mod:`training.reference_returns`: reference returns of the task presets;
* :mod:`training.cli`: the ``ces-train`` command.

A trained agent is a bundle directory; :func:`controllers.load_agent` plays it.  The RL
task presets are registered by :mod:`ces_env` (:mod:`ces_env.env.presets`).  Importing this
package does not import torch; training does (the ``rl`` extra).
"""
