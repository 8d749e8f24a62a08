name: a2c_sweep
description: 'A2C with the walkers preset (two hidden layers of 256 ReLU units, RMSprop)
  on CartPole-v1 (200,000 steps) and Pendulum-v1 (100,000 steps), learning rate 3e-4
  (the preset''s) or 7e-4 (A2C''s usual default) x rollout length 5 or 32 steps per
  env, 3 seeds.

  '
config: walkers
set:
- log.tensorboard=false
grid:
  algo:
  - a2c
  env:
  - CartPole-v1
  - Pendulum-v1
  intrinsic:
  - none
  seeds: 3
  params:
    algo.lr:
    - 0.0003
    - 0.0007
    algo.n_steps:
    - 5
    - 32
budget:
  steps: 100000
  family: {}
  env:
    CartPole-v1: 200000
    Pendulum-v1: 100000
eval:
  every: 10000
  episodes: 10
  deterministic: true
  envs: 5
  epsilon: 0.05
checkpoints: 10
scale: 1.0
device: cpu
exclude: []
references: []
