# TQC (sb3-contrib: SAC with a distributional critic whose top quantiles are dropped) on
# the ces_env RL task presets (see sac.yml for the format and the presets).
# rl-zoo3's format: `ces-train train --algo tqc` reads it, and so does
#   python -m rl_zoo3.train --algo tqc --env ces_env/SemiActiveQuarterCar-Comfort-v1 \
#     --gym-packages ces_env --conf-file training/hyperparams/tqc.yml
# Where it may help: the car does not sense the road, so the return of a state is a wide
# distribution; truncating its top quantiles curbs SAC's overestimation bias.  Unmeasured
# here (a pilot needs a long run); values: sac.yml's, so that the two compare, unless said.
# n_timesteps: about 35 minutes on the project's 2-core CPU, like the other files' budget
# in wall time, not in steps: TQC's quantile critic (2 x 25 quantiles against 46 target
# quantiles, batch 256) makes a gradient step 4x SAC's here (51 against 206 per second,
# one torch thread), so TQC learns at about 50 steps/s.  `--set
# policy_kwargs.n_quantiles=10 top_quantiles_to_drop_per_net=1` is 2.5x faster.
ces_env/SemiActiveQuarterCar-Comfort-v1: &tqc
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  # production sensors plus the Kalman filter's body and wheel velocity estimates, as in
  # sac.yml; road randomisation (docs/training.md) would be, in rl-zoo3's list form:
  #   env_wrapper:
  #     - training.envs.RoadRandomization: {classes: [B, C, D], speeds_m_s: [10, 30]}
  #     - controllers.observers.EstimatorObservation
  env_wrapper: controllers.observers.EstimatorObservation
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  # 64x64 as sac.yml (rl-zoo3's TQC entries use 256x256 to 400x300 for MuJoCo/Bullet
  # bodies; 7 inputs and 1 output need far less); 2 critics of 25 quantiles: TQC's
  # defaults and rl-zoo3's
  policy_kwargs: "dict(net_arch=[64, 64], n_critics=2, n_quantiles=25)"
  learning_rate: !!float 3e-4   # sac.yml; rl-zoo3's TQC: 3e-4 to 7.3e-4
  buffer_size: 300000           # sac.yml; more than the run (rl-zoo3's Bullet: 300 000)
  batch_size: 256               # rl-zoo3's TQC entries
  learning_starts: 5000         # sac.yml (rl-zoo3: 10 000 for 1e6-step runs)
  gamma: 0.99                   # 100 decisions = 0.5 s at 5 ms, as sac.yml
  tau: 0.005                    # SB3/sb3-contrib default (rl-zoo3 0.02 with 8-step bursts)
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.1            # sac.yml: with the initial 1 the entropy bonus dominates
  # TQC's default and the paper's for most tasks (2 of 25 per critic; rl-zoo3 uses 5
  # only for Hopper)
  top_quantiles_to_drop_per_net: 2
ces_env/SemiActiveQuarterCar-RoadHolding-v1: *tqc
ces_env/SemiActiveQuarterCar-Balanced-v1: *tqc
