# PPO on the ces_env RL task presets (see sac.yml for the format and the presets).
# PPO needs many more steps than SAC but runs about 15x faster per step on the project's
# 2-core CPU: 3.3k steps/s with 4 envs and the Kalman observation (3.9k without), so
# n_timesteps 5e6 is about 26 minutes.
ces_env/SemiActiveQuarterCar-Comfort-v1: &ppo
  n_timesteps: !!float 5e6
  policy: MlpPolicy
  # production sensors plus the Kalman filter's body and wheel velocity estimates (the
  # filter of the laws' sensors mode, fed by the same accelerometers and deflection
  # sensor): a single frame of the sensors does not tell the body velocity
  env_wrapper: controllers.observers.EstimatorObservation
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
ces_env/SemiActiveQuarterCar-RoadHolding-v1: *ppo
ces_env/SemiActiveQuarterCar-Balanced-v1: *ppo
# The full car (issue 25; ces_env/SemiActiveFullCar-v1: four corners, one current each,
# `map` fidelity, 5 ms, 10 s episodes on class C at 20 m/s, reward docs/model.md §9.1).
# `ces-train train --algo ppo --env-id ces_env/SemiActiveFullCar-v1` trains it on the
# batched adapter (ces_env.env.sb3.FullCarVecEnv, the default vec env for this id: no
# observation wrapper; the Kalman observer is the quarter car's).  Throughput: 2 300
# steps/s with 8 cars on one core of the project's 2-core CPU under nice -n 10 with the
# machine otherwise quiet (PPO.learn over 3 rollouts after a warm-up), 1 330 steps/s over
# the shipped agent's run with other work on the machine (training/agents/
# ppo-fullcar-s0: 1.95 M steps in 27 minutes, its validation flat from 1.5 M on), so
# n_timesteps 2e6 is 15-27 minutes.
ces_env/SemiActiveFullCar-v1:
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  n_envs: 8                 # the batch: 2 300 steps/s (4 cars: about 1 700)
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"  # ppo.yml's quarter car
  n_steps: 512              # 4 096 steps a rollout with 8 cars (the quarter car's 4 x 1 024)
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
