# The thesis's questions (Partridge, MSc thesis, Bath: how intrinsic motivation changes what DQN and
# PPO learn, and whether the on- and off-policy learner respond differently) on testbeds a CPU can
# afford, with the seeds to answer them: DQN and PPO x none, curiosity, empowerment, RND x three
# MinAtar games (Young & Tian 2019: 10x10 grids, the full 6-action set as the paper) and one sparse
# MiniGrid task (DoorKey-8x8: one reward, for reaching the goal after taking a key and opening a
# door; the agent sees its partial 7x7 view), 5 seeds a cell, 160 cells. IM methods at rlstudy's
# defaults (the papers' forms: reward normalised by the std of its own return, RND trained as
# CleanRL's), not the thesis preset's plain sums. The cells take several sittings: the finished
# cells' data committed under docs/studies/thesis_im_minatar/ counts as done when the study is rerun
# there.
# Budgets (pilot runs of seed 11, not a cell of this study, one core each): DoorKey-8x8 at 300,000
# steps is sparse for a plain learner and found with a bonus: PPO without one was paid in 0 of its 464
# training episodes and scored 0 in every evaluation (50k to 300k); PPO + RND in 4 of 465 (the first at
# step 157,808), and went on to 20 of 984 by 600k (evaluation 0.10 there). DoorKey-6x6 is no test: plain
# PPO solved it by 50k (0.87, 0.97 at 100k). On MinAtar, DQN (the paper's settings, one update per frame)
# scored 7.8 on Breakout at 250k and PPO 4.0 at 500k, against 0.47 for random play; with one update
# every 4 frames DQN scored 2.9 at 100k. Expected cost, measured rates on one core: a DQN MinAtar cell
# (one update per 4 frames) about 12 minutes before IM, a PPO one about 2, a MiniGrid cell 10 to 15;
# with IM up to 2-3x: about 25 CPU hours in all.
# First sitting (PPO + RND on DoorKey-8x8, seeds 0-3, committed): paid in 0, 0, 0 and 6 of about 464
# training episodes (seed 3's six all before step 20,432, from its near-random start) and 0 in every
# evaluation: at 300,000 steps the bonus does not find DoorKey-8x8's reward on most seeds, against
# this file's aim. Before the DoorKey cells go on, the MiniGrid task or its budget is to be chosen
# again on pilot seeds; the MinAtar cells do not depend on it.
# Pilots of session 16 (seeds 11 and 12, PPO, one core each; rewarded training episodes, evaluation):
# - the zoo's view (FlatObsWrapper), 300k: curiosity 0 of 464, 0. Its one-hot mission string is 2,688
#   of the 2,835 inputs and constant on DoorKey: it makes a step about 4.6x dearer (about 400 steps/s
#   against 1,800 without it) and DQN's about 100 to 250 steps/s;
# - the full grid in view (FullyObsWrapper, ImgObsWrapper, FlattenObservation): no longer sparse for
#   the plain learner. Seed 12, 1M: without a bonus 22 of 473 by 300k (evaluation 0.07 at 200k); with
#   RND 218 of 1,692 by 1M but 0.01 at 300k, 0.20 at 1M: on this seed the bonus slows it. Entropy 0.01 instead
#   of the zoo's 0 changes neither (plain 30 of 558 by 350k; RND 210 of 1,686, 0.25 at 1M);
# - the zoo's partial view without the mission (ImgObsWrapper, FlattenObservation), seed 12, 1M: without
#   a bonus 2 of 1,560 episodes rewarded (the first at step 21,608, at random), every evaluation 0;
#   with RND the first reward at step 485,296, then 9,022 of 10,008 episodes by 1M, evaluation 0.97
#   at 800k and 1M. This is the
#   MiniGrid setting now (configs/thesis_im_minatar.yaml, by_family) at 1,000,000 steps; the 4 cells of
#   the first sitting (zoo view, 300k) were dropped. Whether the bonus finds it on most of the study's
#   seeds is for its cells to say. DQN on MiniGrid at 1M was about 50 to 80 minutes a cell here with
#   the full view (one env: steps, wrappers and updates unbatched; a 10k-step profile: the vector env
#   36 %, the updates 26 %): to be measured with this view and made cheaper before those cells run.
# Run: rlstudy study studies/thesis_im_minatar.yaml --out docs/studies/thesis_im_minatar
name: thesis_im_minatar
description: >
  DQN and PPO without intrinsic motivation and with Curiosity (ICM), Empowerment and RND on MinAtar
  Space Invaders, Breakout and Freeway and on MiniGrid DoorKey-8x8, 5 seeds per cell. Questions: how IM
  changes the reward the learner receives and what it learns, performance against no IM (paired by
  seed), the actions taken, and whether on- and off-policy learners respond differently.
config: configs/thesis_im_minatar.yaml
set:
  - log.tensorboard=false
grid:
  algo: [dqn, ppo]
  env: [MinAtar/SpaceInvaders-v0, MinAtar/Breakout-v0, MinAtar/Freeway-v0, MiniGrid-DoorKey-8x8-v0]
  intrinsic: [none, curiosity, empowerment, rnd]
  seeds: 5
budget:
  steps: 500000
  family: {minatar: 500000, minigrid: 1000000}
eval:
  every: 50000
  episodes: 20
  deterministic: false
  epsilon: 0.05
  envs: 10
checkpoints: 5
# normalised scores: 0 at random play (measured here, full action set, 300 episodes), 1 at the MinAtar
# paper's DQN after 5M frames (read off its learning curves); DoorKey: a random agent scores about 0,
# the best possible return is just under 1
scores:
  MinAtar/SpaceInvaders-v0: {random: 2.9, solved: 43}
  MinAtar/Breakout-v0: {random: 0.47, solved: 10}
  MinAtar/Freeway-v0: {random: 0.16, solved: 50}
  MiniGrid-DoorKey-8x8-v0: {random: 0.0, solved: 1.0}
references:
  - {env: MinAtar/SpaceInvaders-v0, algo: dqn, score: 27, frames: 500000, source: "Young & Tian 2019 (MinAtar), DQN learning curve at 0.5M frames, read by eye (one update per frame)"}
  - {env: MinAtar/Breakout-v0, algo: dqn, score: 8.5, frames: 500000, source: "Young & Tian 2019 (MinAtar), DQN learning curve at 0.5M frames, read by eye (one update per frame)"}
  - {env: MinAtar/Freeway-v0, algo: dqn, score: 37, frames: 500000, source: "Young & Tian 2019 (MinAtar), DQN learning curve at 0.5M frames, read by eye (one update per frame)"}
