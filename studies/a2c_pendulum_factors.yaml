# Which of the defaults the walkers preset leaves to rlstudy's A2C classic-control family makes A2C
# solve Pendulum-v1 (a2c_sweep: -178 at the preset's lr 3e-4 with 5-step rollouts; the comparison
# committed on 2026-12-15, before that family existed, ended at -1,344): observation and reward
# normalisation and gSDE exploration switched off one at a time and together, 3 seeds, 100,000 steps.
# Run: rlstudy study studies/a2c_pendulum_factors.yaml --workers 1 --out docs/studies/a2c_pendulum_factors
name: a2c_pendulum_factors
description: >
  A2C with the walkers preset on Pendulum-v1, 100,000 steps, 3 seeds: the family defaults under the
  preset (16 envs, normalised observations and rewards, gSDE exploration) switched off by factor.
config: walkers
set:
  - log.tensorboard=false
grid:
  algo: [a2c]
  env: [Pendulum-v1]
  intrinsic: [none]
  seeds: 3
  params:
    env.normalize_obs: [true, false]
    env.normalize_reward: [true, false]
    algo.sde: [box, false]
budget:
  steps: 100000
eval:
  every: 10000
  episodes: 10
  deterministic: true
  envs: 5
checkpoints: 10
