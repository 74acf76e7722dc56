# The default benchmark suite, sized for a laptop: 2 randomized plant families × 5 training
# seeds of SAC on PolishSphere-v2 with hybrid as the base = 10 training runs of 50k steps
# (about 10 CPU minutes each at the ~90 steps/s of docs/residual_rl.md), then 20 held-out
# test episodes of the 10 residuals and the analytic controllers per family.
#   ortho-gym benchmark --suite benchmarks/suites/default.yml --out ~/ortho-gym-bench --workers 2
# The options are those of the result in docs/residual_rl.md (without them training
# collapses): shaped reward, critic warm-up, the residual anchor, a small initial std.
# Families: plants drawn anew at every reset (ortho_gym.envs.plants): Coulomb friction
# μ ∈ [0.1, 0.5], which no analytic controller models, and an unknown payload of 0.5-2.5 kg;
# a family's `env_kwargs` can set its ranges (plant_ranges).
name: default
envs: [OrthoGym/PolishSphere-v2]
families:
  - friction_random
  - payload_random
base_controllers: [hybrid]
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
