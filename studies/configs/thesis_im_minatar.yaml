# Settings of studies/thesis_im_minatar.yaml beyond the MinAtar and MiniGrid family defaults.
# DQN learns from one batch every 4 frames (the Atari DQN convention, and Obando-Ceron & Castro 2021's
# MinAtar setting) instead of the MinAtar paper's one per frame: a DQN update is most of a MinAtar
# cell's cost on a CPU, so this makes a cell about 3x cheaper; the paper's other settings stay.
by_algo:
  dqn:
    algo:
      train_freq: 4
      gradient_steps: 1
# MiniGrid cells see the zoo's partial 7x7 view without FlatObsWrapper's one-hot mission string (2,688
# of its 2,835 inputs, constant on DoorKey; a step about 4.6x cheaper without it): the image part
# alone, flattened (the study file's comment gives the pilots that chose it).
by_family:
  minigrid:
    env:
      wrappers: [minigrid.wrappers.ImgObsWrapper, gymnasium.wrappers.FlattenObservation]
