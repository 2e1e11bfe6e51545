# PPO with the road-relative reward and dual ascent on its tyre prices (docs/training.md,
# "Road-relative reward"): as ppo.yml, but each class's tyre price starts at 1 and moves at
# every validation by 2 x (r^2 - 0.98^2), r the deterministic policy's RMS tyre load over
# the best constant's on the validation roads of that class (0.98: a 2 % margin for the
# step from the map at 5 ms to the dynamic valve at 1 ms).  Run with a validation every
# 100 000 steps (30 price updates in 3 M steps):
#   ces-train train --algo ppo --hyperparams training/hyperparams/road_relative/ppo_dual_ascent.yml \
#       --total-steps 3000000 --eval-freq 100000 --checkpoint-freq 1000000 \
#       --out runs/ppo-dual-ascent
ces_env/SemiActiveQuarterCar-Comfort-v1:
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  env_wrapper:
    - training.envs.RoadRandomization:
        classes: [C, D]
        speeds_m_s: [15, 20]
        reward: {tyre_price: 1.0, price_rate: 2.0, target_tyre_ratio: 0.98}
    - controllers.observers.RoughnessObservation
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
