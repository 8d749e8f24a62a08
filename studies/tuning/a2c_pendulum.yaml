# A search where a built-in default is weak: A2C on Pendulum-v1 at 100,000 steps.
#
# Why this task: A2C's built-in default (the classic-control family entry: SB3's A2C with the zoo's
# classic setting, 16 envs, normalised observations and rewards, 5-step rollouts, lr 7e-4, gSDE on Box
# actions) does not learn Pendulum-v1 in 100,000 steps: -1,294.4 at its last periodic evaluation (10
# greedy episodes at 100,000 steps, seed 0, measured for this file; -1,249.8 in BENCHMARKS.md, session
# 9); it needs the zoo's 1M steps. The `walkers` preset (lr 3e-4, 256-256 ReLU networks, gamma 0.99 on
# the same defaults) solves it at 100k (-178.3 over 3 seeds, docs/studies/), so a setting that does
# exists at this budget: the search is asked to find one from the default, over the keys the zoo's
# A2C search samples (rl-baselines3-zoo hyperparams_opt.py, sample_a2c_params).
#
# Run (1.48 CPU hours measured: 60 trials, 21 of them pruned, then 5 held-out seeds x 2 configs, on
# one core shared with another run; its result is committed in docs/tunes/a2c_pendulum/):
#   rlstudy tune studies/tuning/a2c_pendulum.yaml --out tunes/a2c_pendulum --workers 2
#   rlstudy tune-status tunes/a2c_pendulum     # while it runs, from another terminal
# Kill it at any time and run the same command again: it resumes. The best config lands in
# tunes/a2c_pendulum/best/Pendulum-v1.yaml, its held-out scores beside the default's in
# tunes/a2c_pendulum/best/best.json and tunes/a2c_pendulum/report/report.md.
name: tune_a2c_pendulum
description: >-
  A2C on Pendulum-v1 at 100,000 steps, from the built-in default (-1,294 at 100k, seed 0): 60 trials
  of 2 seeds, TPE, median pruning on evaluations every 10,000 steps, then the best config and the
  default on 5 held-out seeds.
algo: a2c
env: Pendulum-v1
set: [log.tensorboard=false]
budget: {steps: 100000}
eval: {every: 10000, episodes: 10, deterministic: true, envs: 5}
seeds: 2
space:
  algo.lr: {log_uniform: [1.0e-5, 3.0e-3]}
  algo.n_steps: {choice: [5, 8, 16, 32, 64]}
  algo.gamma: {choice: [0.9, 0.95, 0.98, 0.99, 0.995]}
  algo.gae_lambda: {choice: [0.8, 0.9, 0.92, 0.95, 0.98, 1.0]}
  algo.ent_coef: {log_uniform: [1.0e-8, 1.0e-2]}
  algo.vf_coef: {uniform: [0.2, 1.0]}
  algo.max_grad_norm: {choice: [0.3, 0.5, 1.0, 2.0, 5.0]}
  algo.normalize_advantage: {choice: [false, true]}
  algo.optimizer: {choice: [rmsprop, adam]}
  algo.log_std_init: {uniform: [-2.0, 1.0]}
  algo.net.hidden: {choice: [[64, 64], [256, 256]]}
  algo.net.activation: {choice: [tanh, relu]}
  env.normalize_reward: {choice: [true, false]}
objective: {score: final, aggregate: iqm}
sampler: {name: tpe, seed: 0, startup_trials: 10}
pruner: {name: median, startup_trials: 10, warmup_evals: 2}
trials: 60
holdout: {seeds: 5, baseline: true}
