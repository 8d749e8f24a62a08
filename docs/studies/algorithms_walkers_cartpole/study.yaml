name: algorithms_walkers_cartpole
description: 'REINFORCE and A2C on CartPole-v1 with the walkers preset (two hidden
  layers of 256 ReLU units, lr 3e-4), 200,000 environment steps per cell, 3 seeds:
  the CartPole part of algorithms_walkers.

  '
config: walkers
set:
- log.tensorboard=false
grid:
  algo:
  - reinforce
  - a2c
  env:
  - CartPole-v1
  intrinsic:
  - none
  seeds: 3
  params: {}
budget:
  steps: 200000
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
