# The thesis grid at a size one 2-core machine trains in about an hour: one seed, 2,000 agent steps
# (8,000 frames) per cell, one closing evaluation of 3 episodes. It shows the pipeline and the first,
# very early signals (reward signal, actions), not trained agents: the thesis trained for far longer.
# Run: rlstudy study studies/thesis_im_atari_quick.yaml --workers 2 --out docs/studies/thesis_im_atari_quick
# Intrinsic motivation on- vs off-policy (Partridge, MSc thesis, Bath): DQN (off-policy) and PPO
# (on-policy), each without IM, with Curiosity (ICM) and with Empowerment, on Space Invaders, Q*bert
# and Montezuma's Revenge: 18 models, the `thesis` preset
# (Table 3.2). The IM methods' names are intrinsic.name values; cells with a method that is not
# installed yet are refused when the file is read (`rlstudy list` shows what is there).

name: thesis_im_atari_quick
description: >
  DQN and PPO with no intrinsic motivation, Curiosity and Empowerment on three Atari games, with the
  thesis's hyperparameters. Questions: how IM changes the reward signal and learning, performance,
  the actions agents take, and whether on- and off-policy learners respond differently.
config: thesis
set:
  - log.tensorboard=false
grid:
  algo: [dqn, ppo]
  env: [ALE/SpaceInvaders-v5, ALE/Qbert-v5, ALE/MontezumaRevenge-v5]
  intrinsic: [none, curiosity, empowerment]
  seeds: 1
budget:
  steps: 2000   # environment (agent) steps per cell; 4 frames each
eval:
  every: 2000
  episodes: 3
  # sampled actions for both learners: PPO's greedy policy collapses on Atari, and DQN samples
  # epsilon-greedily at its current epsilon
  deterministic: false
  envs: 3
checkpoints: 2
references:
  - {env: ALE/SpaceInvaders-v5, algo: dqn, score: 1976, frames: 50000000, source: "Mnih et al. 2015 (Nature DQN), Extended Data Table 2"}
  - {env: ALE/Qbert-v5, algo: dqn, score: 10596, frames: 50000000, source: "Mnih et al. 2015 (Nature DQN), Extended Data Table 2"}
  - {env: ALE/MontezumaRevenge-v5, algo: dqn, score: 0, frames: 50000000, source: "Mnih et al. 2015 (Nature DQN), Extended Data Table 2"}
  - {env: ALE/SpaceInvaders-v5, algo: ppo, score: 942.5, frames: 40000000, source: "Schulman et al. 2017 (PPO), Table 6"}
  - {env: ALE/Qbert-v5, algo: ppo, score: 14293.3, frames: 40000000, source: "Schulman et al. 2017 (PPO), Table 6"}
  - {env: ALE/MontezumaRevenge-v5, algo: ppo, score: 42.0, frames: 40000000, source: "Schulman et al. 2017 (PPO), Table 6"}
