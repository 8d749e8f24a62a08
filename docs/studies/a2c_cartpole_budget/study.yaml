name: a2c_cartpole_budget
description: 'A2C with the walkers preset (lr 3e-4, 5-step rollouts) on CartPole-v1
  for 1,000,000 steps, 3 seeds.

  '
config: walkers
set:
- log.tensorboard=false
grid:
  algo:
  - a2c
  env:
  - CartPole-v1
  intrinsic:
  - none
  seeds: 3
  params: {}
budget:
  steps: 1000000
  episodes: null
  family: {}
  env: {}
eval:
  every: 50000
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
