# SAC hyperparameters for the OrthoGym suite, in the rl-zoo3 format (hyperparams/<algo>.yml):
#   ortho-gym train --env OrthoGym/PolishSphere-v2 --hyperparams hyperparams/ortho_gym.yml ...
#   python -m rl_zoo3.train --algo sac --gym-packages ortho_gym --env OrthoGym/PolishSphere-v2 \
#       -conf hyperparams/ortho_gym.yml
# The policy acts at 50 Hz; an episode is duration × 50 steps. gamma = 0.95 (a 20-step,
# 0.4 s horizon) is enough: the closed loop of the base controller settles in ~50 ms, so a
# residual torque shows its effect on the errors within a few policy steps.
# One gradient step every 2 env steps (train_freq 2): the update, not the simulation, is the
# cost on a 2-core machine; see docs/residual_rl.md for the measured throughput.
# learning_starts 0: no uniform-random warm-up (full-authority random residuals lift the tool
# off the surface); ortho-gym train's --critic-warmup holds the actor at the zero residual
# instead. The result in docs/residual_rl.md also used --shaped-reward 0.01 100
# --initial-std 0.1 --critic-warmup 10000 --residual-l2 5 (ortho-gym train options, not
# rl-zoo3 keys, so this file stays valid for rl_zoo3).
OrthoGym/PolishSphere-v2: &sac_default
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  gamma: 0.95
  tau: 0.01
  train_freq: 2
  gradient_steps: 1
  learning_starts: 0
  ent_coef: auto_0.1
  policy_kwargs: "dict(net_arch=[128, 128])"
OrthoGym/PlanarCircle-v2:
  <<: *sac_default
  n_timesteps: !!float 5e4
OrthoGym/PolishPlane-v2:
  <<: *sac_default
OrthoGym/GrindCylinder-v2:
  <<: *sac_default
OrthoGym/PolishPanel-v2:
  <<: *sac_default
OrthoGym/WriteBoard-v2:
  <<: *sac_default
OrthoGym/Contact-v2:
  <<: *sac_default
