name: tune_a2c_pendulum
description: 'A2C on Pendulum-v1 at 100,000 steps, from the built-in default (-1,294
  at 100k, seed 0): 60 trials of 2 seeds, TPE, median pruning on evaluations every
  10,000 steps, then the best config and the default on 5 held-out seeds.'
algo: a2c
env: Pendulum-v1
intrinsic: none
config: null
set:
- log.tensorboard=false
budget:
  steps: 100000
  episodes: null
  family: {}
  env: {}
eval:
  every: 10000
  episodes: 10
  deterministic: true
  envs: 5
  epsilon: 0.05
seeds: 2
space:
  algo.lr:
    log_uniform:
    - 1.0e-05
    - 0.003
  algo.n_steps:
    choice:
    - 5
    - 8
    - 16
    - 32
    - 64
  algo.gamma:
    choice:
    - 0.9
    - 0.95
    - 0.98
    - 0.99
    - 0.995
  algo.gae_lambda:
    choice:
    - 0.8
    - 0.9
    - 0.92
    - 0.95
    - 0.98
    - 1.0
  algo.ent_coef:
    log_uniform:
    - 1.0e-08
    - 0.01
  algo.vf_coef:
    uniform:
    - 0.2
    - 1.0
  algo.max_grad_norm:
    choice:
    - 0.3
    - 0.5
    - 1.0
    - 2.0
    - 5.0
  algo.normalize_advantage:
    choice:
    - false
    - true
  algo.optimizer:
    choice:
    - rmsprop
    - adam
  algo.log_std_init:
    uniform:
    - -2.0
    - 1.0
  algo.net.hidden:
    choice:
    - - 64
      - 64
    - - 256
      - 256
  algo.net.activation:
    choice:
    - tanh
    - relu
  env.normalize_reward:
    choice:
    - true
    - false
objective:
  score: final
  aggregate: iqm
sampler:
  name: tpe
  seed: 0
  startup_trials: 10
pruner:
  name: median
  startup_trials: 10
  warmup_evals: 2
  min_evals: null
  reduction_factor: 3
trials: 60
holdout:
  seeds: 5
  baseline: true
scores: {}
storage: null
device: cpu
