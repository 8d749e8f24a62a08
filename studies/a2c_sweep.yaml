# Why A2C trails in algorithms_walkers (CartPole 56, Pendulum -1,344 with the walkers preset's lr 3e-4)
# where its seed study says A2C did better than REINFORCE on CartPole and solved Pendulum: A2C's
# learning rate and rollout length swept on both tasks with the walkers preset, 3 seeds, the
# comparison's own budgets. Cheap cells (A2C runs at several thousand steps per second here).
# Run: rlstudy study studies/a2c_sweep.yaml --workers 1 --out docs/studies/a2c_sweep
name: a2c_sweep
description: >
  A2C with the walkers preset (two hidden layers of 256 ReLU units, RMSprop) on CartPole-v1 (200,000
  steps) and Pendulum-v1 (100,000 steps), learning rate 3e-4 (the preset's) or 7e-4 (A2C's usual
  default) x rollout length 5 or 32 steps per env, 3 seeds.
config: walkers
set:
  - log.tensorboard=false
grid:
  algo: [a2c]
  env: [CartPole-v1, Pendulum-v1]
  intrinsic: [none]
  seeds: 3
  params:
    algo.lr: [3.0e-4, 7.0e-4]
    algo.n_steps: [5, 32]
budget:
  steps: 100000
  env:
    CartPole-v1: 200000
    Pendulum-v1: 100000
eval:
  every: 10000
  episodes: 10
  deterministic: true
  envs: 5
checkpoints: 10
