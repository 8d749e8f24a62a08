# The Pendulum part of algorithms_walkers.yaml (A2C, DDPG and SAC, `walkers` preset, 3 seeds, full
# budget of 100,000 steps per cell). Its report: docs/studies/algorithms_walkers_pendulum/
# Run: rlstudy study studies/algorithms_walkers_pendulum.yaml --workers 1 --out docs/studies/algorithms_walkers_pendulum
name: algorithms_walkers_pendulum
description: >
  A2C, DDPG and SAC on Pendulum-v1 with the walkers preset (two hidden layers of 256 ReLU units,
  the study's DDPG/SAC settings), 100,000 environment steps per cell, 3 seeds: the Pendulum part of
  algorithms_walkers.
config: walkers
set:
  - log.tensorboard=false
grid:
  algo: [a2c, ddpg, sac]
  env: [Pendulum-v1]
  intrinsic: [none]
  seeds: 3
budget:
  steps: 100000
eval:
  every: 10000
  episodes: 10
  deterministic: true
  envs: 5
checkpoints: 10
