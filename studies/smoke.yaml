# A study that runs in seconds: PPO and DQN on CartPole, no intrinsic motivation, two seeds.
# For tests and a first look: rlstudy study studies/smoke.yaml --out runs/smoke && rlstudy report runs/smoke
name: smoke
description: PPO (on-policy) and DQN (off-policy) on CartPole-v1 for a few thousand steps, two seeds.
set:
  - log.tensorboard=false
grid:
  algo: [ppo, dqn]
  env: [CartPole-v1]
  intrinsic: [none]
  seeds: 2
budget:
  steps: 2048
eval:
  every: 1024
  episodes: 3
  deterministic: true
  envs: 3
checkpoints: 4
