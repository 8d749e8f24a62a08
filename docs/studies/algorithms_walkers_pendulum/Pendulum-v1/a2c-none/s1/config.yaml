algo:
  name: a2c
  gamma: 0.99
  lr: 0.0003
  adam_eps: 1.0e-05
  max_grad_norm: 0.5
  net:
    hidden:
    - 256
    - 256
    activation: relu
    cnn: nature
    ortho_init: false
  n_steps: 5
  log_std_init: 0.0
  sde: box
  sde_sample_freq: -1
  value_heads: 1
  adv_coef: 2.0
  adv_coef2: 1.0
  optimizer: rmsprop
  rmsprop_alpha: 0.99
  rmsprop_eps: 1.0e-05
  gae_lambda: 1.0
  ent_coef: 0.0
  vf_coef: 0.5
  normalize_advantage: false
env:
  id: Pendulum-v1
  num_envs: 16
  vectorization: auto
  max_episode_steps: null
  normalize_obs: true
  normalize_reward: true
  clip_obs: 10.0
  kwargs: {}
  atari:
    frame_skip: 4
    screen_size: 84
    grayscale: true
    frame_stack: 4
    noop_max: 30
    sticky_actions: 0.25
    terminal_on_life_loss: false
    clip_reward: true
    full_action_space: false
    fire_reset: true
    threads: 0
train:
  total_steps: 100000
  total_episodes: null
  seed: 1
  device: cpu
  torch_threads: 1
  eval_every: 10000
  eval_episodes: 10
  eval_envs: 5
  eval_deterministic: true
  eval_epsilon: 0.05
  stop_at_return: null
  progress: false
log:
  tensorboard: false
  return_window: 100
checkpoint:
  every_steps: 10000
  every_episodes: null
  keep: 10
  save_replay: true
  save_best: true
intrinsic:
  name: none
  coef: 1.0
  normalize: true
  episodic: true
  gamma: 0.99
  lr: 0.001
  adam_eps: 1.0e-08
  max_grad_norm: null
  update_every: 1
  epochs: 1
  minibatches: 1
