# PPO as a residual policy on the tuned skyhook with the dual-ascent road-relative reward
# (issue 21, docs/training.md "Residual on skyhook"): the policy's action is added to the
# action of the project's tuned continuous skyhook in sensors mode
# (controllers.observers.SkyhookResidual), so a zero residual is skyhook[sensors]; comfort
# and dynamic tyre load are charged relative to each road's best constant current, and
# each class's tyre price moves at every validation by 2 x (r^2 - 0.98^2) (r: the
# deterministic policy's RMS tyre load over the best constant's on that class's
# validation roads; 0.98 and the rate are ppo_dual_ascent.yml's).  The model kept is the
# one with the best goal score (--select-by auto = goal: Wk relative to each road's best
# constant, tyre load above 0.98 x the best constant's penalised).
#   ces-train train --algo ppo --hyperparams training/hyperparams/road_relative/ppo_residual_dual.yml \
#       --eval-freq 100000 --checkpoint-freq 500000 --out runs/ppo-residual-dual
ces_env/SemiActiveQuarterCar-Comfort-v1:
  n_timesteps: !!float 2.5e6
  policy: MlpPolicy
  env_wrapper:
    - training.envs.RoadRandomization:
        classes: [C, D]
        speeds_m_s: [15, 20]
        reward: {tyre_price: 1.0, price_rate: 2.0, target_tyre_ratio: 0.98}
    - controllers.observers.SkyhookResidual
  n_envs: 8
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.5)"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
