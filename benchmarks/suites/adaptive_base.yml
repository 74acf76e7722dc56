# A second base for the residual: SAC on top of `adaptive`, the best analytic controller of the
# payload family in the default suite (docs/benchmark.md). Same options and budget as
# default.yml; one family, 5 training seeds of 50k steps = 5 training runs.
#   ortho-gym benchmark --suite benchmarks/suites/adaptive_base.yml --out ~/ortho-gym-bench-adaptive --workers 2
name: adaptive_base
envs: [OrthoGym/PolishSphere-v2]
families:
  - payload_random
base_controllers: [adaptive]
algorithms:
  - name: sac
    algo: sac
    hyperparams_file: ../../hyperparams/ortho_gym.yml
    shaped_reward: {scale: 0.01, failure_penalty: 100}
    critic_warmup: 10000
    residual_l2: 5.0
    initial_std: 0.1
    eval_freq: 10000
    eval_episodes: 5
    checkpoint_freq: 10000
seeds: [0, 1, 2, 3, 4]
timesteps: 50000
test_episodes: 20
reference: hybrid
model: best
