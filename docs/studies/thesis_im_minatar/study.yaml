name: thesis_im_minatar
description: 'DQN and PPO without intrinsic motivation and with Curiosity (ICM), Empowerment
  and RND on MinAtar Space Invaders, Breakout and Freeway and on MiniGrid DoorKey-8x8,
  5 seeds per cell. Questions: how IM changes the reward the learner receives and
  what it learns, performance against no IM (paired by seed), the actions taken, and
  whether on- and off-policy learners respond differently.

  '
config: /tmp/snap16c/studies/configs/thesis_im_minatar.yaml
set:
- log.tensorboard=false
grid:
  algo:
  - dqn
  - ppo
  env:
  - MinAtar/SpaceInvaders-v0
  - MinAtar/Breakout-v0
  - MinAtar/Freeway-v0
  - MiniGrid-DoorKey-8x8-v0
  intrinsic:
  - none
  - curiosity
  - empowerment
  - rnd
  seeds: 5
  params: {}
budget:
  steps: 500000
  episodes: null
  family:
    minatar: 500000
    minigrid: 1000000
  env: {}
eval:
  every: 50000
  episodes: 20
  deterministic: false
  envs: 10
  epsilon: 0.05
checkpoints: 5
scale: 1.0
device: cpu
exclude: []
references:
- env: MinAtar/SpaceInvaders-v0
  score: 27.0
  frames: 500000
  source: Young & Tian 2019 (MinAtar), DQN learning curve at 0.5M frames, read by
    eye (one update per frame)
  algo: dqn
- env: MinAtar/Breakout-v0
  score: 8.5
  frames: 500000
  source: Young & Tian 2019 (MinAtar), DQN learning curve at 0.5M frames, read by
    eye (one update per frame)
  algo: dqn
- env: MinAtar/Freeway-v0
  score: 37.0
  frames: 500000
  source: Young & Tian 2019 (MinAtar), DQN learning curve at 0.5M frames, read by
    eye (one update per frame)
  algo: dqn
scores:
  MinAtar/SpaceInvaders-v0:
    random: 2.9
    solved: 43.0
  MinAtar/Breakout-v0:
    random: 0.47
    solved: 10.0
  MinAtar/Freeway-v0:
    random: 0.16
    solved: 50.0
  MiniGrid-DoorKey-8x8-v0:
    random: 0.0
    solved: 1.0
report:
  x_axis: steps
