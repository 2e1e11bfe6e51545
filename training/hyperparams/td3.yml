# TD3 on the ces_env RL task presets (see sac.yml for the format and the presets).
ces_env/SemiActiveQuarterCar-Comfort-v1: &td3
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  # production sensors plus the Kalman filter's body and wheel velocity estimates (the
  # filter of the laws' sensors mode, fed by the same accelerometers and deflection
  # sensor): a single frame of the sensors does not tell the body velocity
  env_wrapper: controllers.observers.EstimatorObservation
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  policy_kwargs: "dict(net_arch=[64, 64])"
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.2       # in the normalised action: 0.13 A
ces_env/SemiActiveQuarterCar-RoadHolding-v1: *td3
ces_env/SemiActiveQuarterCar-Balanced-v1: *td3
