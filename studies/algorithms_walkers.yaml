# Evaluating deep RL algorithms (Pradhan): REINFORCE and A2C on CartPole; A2C, DDPG and SAC on
# Pendulum and MuJoCo Ant; SAC on Humanoid; with the `walkers` preset (two hidden layers of 256 ReLU
# units, the study's DDPG/SAC settings). The grid is the full product less `exclude`.
name: algorithms_walkers
description: >
  REINFORCE, A2C, DDPG and SAC compared by reward and loss curves on CartPole, Pendulum, Ant and
  Humanoid, as in the study (no intrinsic motivation).
config: walkers
set:
  - log.tensorboard=false
grid:
  algo: [reinforce, a2c, ddpg, sac]
  env: [CartPole-v1, Pendulum-v1, Ant-v5, Humanoid-v5]
  intrinsic: [none]
  seeds: 3
budget:
  steps: 200000
  env:
    CartPole-v1: 200000
    Pendulum-v1: 100000
    Ant-v5: 500000
    Humanoid-v5: 1000000
eval:
  every: 10000
  episodes: 10
  deterministic: true
  envs: 5
checkpoints: 10
exclude:
  - {env: CartPole-v1, algo: ddpg}
  - {env: CartPole-v1, algo: sac}
  - {env: Pendulum-v1, algo: reinforce}
  - {env: Ant-v5, algo: reinforce}
  - {env: Humanoid-v5, algo: reinforce}
  - {env: Humanoid-v5, algo: a2c}
  - {env: Humanoid-v5, algo: ddpg}
