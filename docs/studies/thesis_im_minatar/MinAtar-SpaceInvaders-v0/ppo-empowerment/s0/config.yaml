algo:
  name: ppo
  gamma: 0.99
  lr: lin_2.5e-4
  adam_eps: 1.0e-05
  max_grad_norm: 0.5
  net:
    hidden:
    - 64
    - 64
    activation: tanh
    cnn: nature
    ortho_init: true
  n_steps: 128
  log_std_init: 0.0
  sde: false
  sde_sample_freq: -1
  value_heads: 1
  adv_coef: 2.0
  adv_coef2: 1.0
  epochs: 4
  batch_size: 256
  gae_lambda: 0.95
  clip: lin_0.1
  clip_value: null
  ent_coef: 0.01
  vf_coef: 0.5
  normalize_advantage: true
  target_kl: null
env:
  id: MinAtar/SpaceInvaders-v0
  imports: []
  wrappers: []
  num_envs: 8
  vectorization: auto
  max_episode_steps: null
  normalize_obs: false
  normalize_reward: false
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
  total_steps: 500000
  total_episodes: null
  seed: 0
  device: cpu
  torch_threads: 1
  eval_every: 50000
  eval_episodes: 20
  eval_envs: 10
  eval_deterministic: false
  eval_epsilon: 0.05
  stop_at_return: null
  progress: false
log:
  tensorboard: false
  return_window: 100
checkpoint:
  every_steps: 100000
  every_episodes: null
  keep: 5
  save_replay: true
  save_best: true
intrinsic:
  name: empowerment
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
  bound: js
  softplus_beta: 1.0
  weight: 1.0
  reward: state
  action_samples: 8
  feature_dim: 64
  hidden:
  - 128
  activation: relu
  cnn: nature
