name: a2c_pendulum_factors
description: 'A2C with the walkers preset on Pendulum-v1, 100,000 steps, 3 seeds:
  the family defaults under the preset (16 envs, normalised observations and rewards,
  gSDE exploration) switched off by factor.

  '
config: walkers
set:
- log.tensorboard=false
grid:
  algo:
  - a2c
  env:
  - Pendulum-v1
  intrinsic:
  - none
  seeds: 3
  params:
    env.normalize_obs:
    - true
    - false
    env.normalize_reward:
    - true
    - false
    algo.sde:
    - box
    - false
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
