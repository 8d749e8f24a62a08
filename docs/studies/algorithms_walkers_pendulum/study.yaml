name: algorithms_walkers_pendulum
description: 'A2C, DDPG and SAC on Pendulum-v1 with the walkers preset (two hidden
  layers of 256 ReLU units, the study''s DDPG/SAC settings), 100,000 environment steps
  per cell, 3 seeds: the Pendulum part of algorithms_walkers.

  '
config: walkers
set:
- log.tensorboard=false
grid:
  algo:
  - a2c
  - ddpg
  - sac
  env:
  - Pendulum-v1
  intrinsic:
  - none
  seeds: 3
  params: {}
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
checkpoints: 10
scale: 1.0
device: cpu
exclude: []
references: []
scores: {}
report:
  x_axis: steps
