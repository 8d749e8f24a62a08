# Is A2C's CartPole-v1 showing in algorithms_walkers (the preset's lr 3e-4, 5-step rollouts: 129 at
# 200,000 steps) a matter of budget? The same cells at 1,000,000 steps (rl-baselines3-zoo's A2C
# reaches 500 at 500,000 with lr 7e-4), 3 seeds.
# Run: rlstudy study studies/a2c_cartpole_budget.yaml --workers 1 --out docs/studies/a2c_cartpole_budget
name: a2c_cartpole_budget
description: >
  A2C with the walkers preset (lr 3e-4, 5-step rollouts) on CartPole-v1 for 1,000,000 steps, 3 seeds.
config: walkers
set:
  - log.tensorboard=false
grid:
  algo: [a2c]
  env: [CartPole-v1]
  intrinsic: [none]
  seeds: 3
budget:
  steps: 1000000
eval:
  every: 50000
  episodes: 10
  deterministic: true
  envs: 5
checkpoints: 10
