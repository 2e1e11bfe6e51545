# RecurrentPPO (sb3-contrib; rl-zoo3 calls it ppo_lstm) on the ces_env RL task presets
# (see sac.yml for the format and the presets).
# rl-zoo3's format: `ces-train train --algo ppo_lstm` reads it, and so does
#   python -m rl_zoo3.train --algo ppo_lstm --env ces_env/SemiActiveQuarterCar-Comfort-v1 \
#     --gym-packages ces_env --conf-file training/hyperparams/ppo_lstm.yml
# Where it may help: partial observability.  The car senses accelerations and deflection,
# not the road or the body velocity; the LSTM can integrate what one frame does not tell
# (remaining filter error, the valve's state, the road's recent roughness).  The LSTM state
# is carried across steps and zeroed at each episode start, in training, in the
# training-time evaluation and in the harness (controllers.load_agent).  Unmeasured here
# (a pilot needs a long run); values: ppo.yml's, so that the two compare, unless said.
# n_timesteps: about 32 minutes on the project's 2-core CPU: RecurrentPPO trains at about
# 520 steps/s there with 4 envs (one torch thread; PPO: 3 000-4 000), the LSTM's
# backpropagation through each minibatch's sequences taking most of it.
ces_env/SemiActiveQuarterCar-Comfort-v1: &ppo_lstm
  n_timesteps: !!float 1e6
  policy: MlpLstmPolicy         # rl-zoo3's ppo_lstm entries
  # the Kalman estimates as in ppo.yml (the observation that measurably works for PPO);
  # `--set env_wrapper=null` leaves the integration to the LSTM alone
  env_wrapper: controllers.observers.EstimatorObservation
  n_envs: 4                     # ppo.yml (rl-zoo3's PendulumNoVel-v1: 4)
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  # rl-zoo3's continuous ppo_lstm entries (PendulumNoVel-v1, BipedalWalker-v3): one 64
  # layer per head after a 64-unit LSTM, a separate critic LSTM, no orthogonal init;
  # log_std_init -1 from ppo.yml (actions start near the mean, 0.37 std)
  policy_kwargs: "dict(net_arch=dict(pi=[64], vf=[64]), lstm_hidden_size=64,
                       enable_critic_lstm=True, ortho_init=False, log_std_init=-1.0)"
  n_steps: 1024                 # ppo.yml, rl-zoo3's PendulumNoVel-v1
  batch_size: 256               # ppo.yml (sequences of up to 256 steps per minibatch)
  n_epochs: 10
  learning_rate: !!float 3e-4   # ppo.yml (rl-zoo3's PendulumNoVel-v1: 1e-3, gamma 0.9)
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
ces_env/SemiActiveQuarterCar-RoadHolding-v1: *ppo_lstm
ces_env/SemiActiveQuarterCar-Balanced-v1: *ppo_lstm
