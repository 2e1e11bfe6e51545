# PPO with the road-relative reward (docs/training.md, "Road-relative reward"): the goal of
# issue 10 priced in its own terms.  Each episode draws ISO 8608 class C or D and a speed
# in 15-20 m/s; comfort and dynamic tyre load are charged relative to that road's best
# constant current (training/data/road_references.json), each at the same price
# (tyre_price 1: a 1 % change of either costs the same), and the agent also sees the
# wheel accelerometer's running RMS (how rough the road is).  The shipped agent
# training/agents/ppo-road-relative-s0 was trained with this file:
#   ces-train train --algo ppo --hyperparams training/hyperparams/road_relative/ppo.yml \
#       --total-steps 3000000 --eval-freq 250000 --checkpoint-freq 1000000 \
#       --out runs/ppo-road-relative
ces_env/SemiActiveQuarterCar-Comfort-v1:
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  env_wrapper:
    - training.envs.RoadRandomization:
        classes: [C, D]
        speeds_m_s: [15, 20]
        reward: {tyre_price: 1.0}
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
