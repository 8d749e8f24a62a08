# The best config of search tune_a2c_pendulum: trial 54, score -150.5 (final, IQM over 2 seed(s)), values lr 0.00139, n_steps 8, gamma 0.95, gae_lambda 0.92, ent_coef 5.03e-07, vf_coef 0.822, max_grad_norm 2, normalize_advantage false, optimizer rmsprop, log_std_init 0.264, hidden [256, 256], activation relu, normalize_reward true.
# rlstudy train --config docs/tunes/a2c_pendulum/best/Pendulum-v1.yaml
algo:
  name: a2c
  gamma: 0.95
  lr: 0.0013933987400277946
  adam_eps: 1.0e-05
  max_grad_norm: 2.0
  net:
    hidden:
    - 256
    - 256
    activation: relu
    cnn: nature
    ortho_init: false
  n_steps: 8
  log_std_init: 0.26382736970477794
  sde: box
  sde_sample_freq: -1
  value_heads: 1
  adv_coef: 2.0
  adv_coef2: 1.0
  optimizer: rmsprop
  rmsprop_alpha: 0.99
  rmsprop_eps: 1.0e-05
  gae_lambda: 0.92
  ent_coef: 5.034994565621843e-07
  vf_coef: 0.8217318387972736
  normalize_advantage: false
env:
  id: Pendulum-v1
  imports: []
  wrappers: []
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
  seed: 2
  device: cpu
  torch_threads: null
  eval_every: 10000
  eval_episodes: 10
  eval_envs: 5
  eval_deterministic: true
  eval_epsilon: 0.05
  stop_at_return: null
  progress: true
log:
  tensorboard: false
  return_window: 100
checkpoint:
  every_steps: null
  every_episodes: null
  keep: 3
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
