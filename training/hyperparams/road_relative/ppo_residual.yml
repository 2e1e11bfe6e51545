# PPO as a residual policy on the tuned skyhook (issue 21, docs/training.md "Residual on
# skyhook"): the policy's action is added to the action of the project's tuned
# continuous skyhook in sensors mode (controllers.observers.SkyhookResidual), so a zero
# residual is skyhook[sensors] and the agent learns only the corrections, here priced by
# the road-relative reward of ppo.yml (comfort and dynamic tyre load relative to each
# road's best constant current, tyre price 1) on classes C and D at 15-20 m/s.
#   ces-train train --algo ppo --hyperparams training/hyperparams/road_relative/ppo_residual.yml \
#       --out runs/ppo-residual
ces_env/SemiActiveQuarterCar-Comfort-v1:
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  env_wrapper:
    - training.envs.RoadRandomization:
        classes: [C, D]
        speeds_m_s: [15, 20]
        reward: {tyre_price: 1.0}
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
