# SAC on the ces_env RL task presets (ces_env/presets.py: map fidelity, 5 ms, 5 s episodes,
# reward per second with passive softest at about -1 per second).
# rl-zoo3's format: `ces-train train --algo sac` reads it, and so does
#   python -m rl_zoo3.train --algo sac --env ces_env/SemiActiveQuarterCar-Comfort-v1 \
#     --gym-packages ces_env --conf-file training/hyperparams/sac.yml
# n_timesteps: about 25 minutes on the project's 2-core CPU (SAC with 64x64 networks learns
# at about 200 steps/s there with one torch thread; 256x256 at about 90).
ces_env/SemiActiveQuarterCar-Comfort-v1: &sac
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  # production sensors plus the Kalman filter's body and wheel velocity estimates (the
  # filter of the laws' sensors mode, fed by the same accelerometers and deflection
  # sensor): a single frame of the sensors does not tell the body velocity
  env_wrapper: controllers.observers.EstimatorObservation
  # observations and rewards normalised; the statistics are saved with the model
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  policy_kwargs: "dict(net_arch=[64, 64])"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99          # 100 decisions = 0.5 s at 5 ms, half a body-mode period
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.1   # initial 0.1: with 1 it dominates the small per-step reward for long
ces_env/SemiActiveQuarterCar-RoadHolding-v1: *sac
ces_env/SemiActiveQuarterCar-Balanced-v1: *sac
