# CrossQ (sbx-rl, JAX: the rl-jax extra) hyperparameters for the OrthoGym suite, in the rl-zoo3
# format (hyperparams/<algo>.yml):
#   ortho-gym train --algo crossq --env OrthoGym/PolishSphere-v2 \
#       --hyperparams hyperparams/ortho_gym_crossq.yml ...
#   python -m rl_zoo3.train --algo crossq --gym-packages ortho_gym --env OrthoGym/PolishSphere-v2 \
#       -conf hyperparams/ortho_gym_crossq.yml
# The same sizes and rates of data as the SAC entry of ortho_gym.yml ([128, 128] actor and
# critics, batch 256, gamma 0.95, one critic update every 2 env steps, no random warm-up); the
# learning rate and policy_delay (one actor update every 3 critic updates) are CrossQ's own
# defaults (Bhatt et al., ICLR 2024; sbx). CrossQ has no target networks, hence no tau. The
# same ortho-gym train options apply (--shaped-reward, --initial-std, --critic-warmup,
# --residual-l2): they are not rl-zoo3 keys. Measured throughput: benchmarks/learners.py.
OrthoGym/PolishSphere-v2: &crossq_default
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  gamma: 0.95
  train_freq: 2
  gradient_steps: 1
  policy_delay: 3
  learning_starts: 0
  ent_coef: auto_0.1
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], qf=[128, 128]))"
OrthoGym/PlanarCircle-v2:
  <<: *crossq_default
  n_timesteps: !!float 5e4
OrthoGym/PolishPlane-v2:
  <<: *crossq_default
OrthoGym/GrindCylinder-v2:
  <<: *crossq_default
OrthoGym/PolishPanel-v2:
  <<: *crossq_default
OrthoGym/WriteBoard-v2:
  <<: *crossq_default
OrthoGym/Contact-v2:
  <<: *crossq_default
