# The thesis grid at the size one 2-core machine trains in about two hours next to other work: one
# seed, 8,000 agent steps (32,000 frames) per cell, evaluations at 4,000 and 8,000 steps of 5 episodes
# each with sampled actions. Four times the quick look's budget and still far below the thesis's own
# training: early learning, not trained agents.
# Run: rlstudy study studies/thesis_im_atari_2h.yaml --workers 2 --out docs/studies/thesis_im_atari_2h
name: thesis_im_atari_2h
description: >
  DQN and PPO with no intrinsic motivation, Curiosity and Empowerment on three Atari games, with the
  thesis's hyperparameters, 8,000 agent steps per cell, one seed. Questions: how IM changes the reward
  signal and learning, performance, the actions agents take, and whether on- and off-policy learners
  respond differently.
config: thesis
set:
  - log.tensorboard=false
grid:
  algo: [dqn, ppo]
  env: [ALE/SpaceInvaders-v5, ALE/Qbert-v5, ALE/MontezumaRevenge-v5]
  intrinsic: [none, curiosity, empowerment]
  seeds: 1
budget:
  steps: 8000   # environment (agent) steps per cell; 4 frames each
eval:
  every: 4000
  episodes: 5
  # sampled actions for both learners: PPO's greedy policy collapses on Atari, and DQN samples
  # epsilon-greedily at its current epsilon
  deterministic: false
  envs: 5
checkpoints: 4
references:
  - {env: ALE/SpaceInvaders-v5, algo: dqn, score: 1976, frames: 50000000, source: "Mnih et al. 2015 (Nature DQN), Extended Data Table 2"}
  - {env: ALE/Qbert-v5, algo: dqn, score: 10596, frames: 50000000, source: "Mnih et al. 2015 (Nature DQN), Extended Data Table 2"}
  - {env: ALE/MontezumaRevenge-v5, algo: dqn, score: 0, frames: 50000000, source: "Mnih et al. 2015 (Nature DQN), Extended Data Table 2"}
  - {env: ALE/SpaceInvaders-v5, algo: ppo, score: 942.5, frames: 40000000, source: "Schulman et al. 2017 (PPO), Table 6"}
  - {env: ALE/Qbert-v5, algo: ppo, score: 14293.3, frames: 40000000, source: "Schulman et al. 2017 (PPO), Table 6"}
  - {env: ALE/MontezumaRevenge-v5, algo: ppo, score: 42.0, frames: 40000000, source: "Schulman et al. 2017 (PPO), Table 6"}
