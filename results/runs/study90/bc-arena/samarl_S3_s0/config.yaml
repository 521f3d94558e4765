name: bench_samarl_S3_s0
method: samarl
env:
  num_robots: 3
  num_humans: 10
  time_step: 0.25
  time_limit: 50.0
  circle_radius: 5.0
  spawn_noise: 0.5
  spawn_clearance: 0.2
  human_radius: 0.3
  human_v_pref: 1.0
  human_goal_changing: true
  robot_radius: 0.3
  robot_v_pref: 1.0
  orca_neighbor_dist: 10.0
  orca_max_neighbors: 10
  orca_time_horizon: 5.0
  orca_time_horizon_obst: 5.0
  orca_safety_space: 0.15
  max_accel: 5.0
  max_turn_deg: 15.0
  min_turn_radius: 1.0
  rotate_in_place_speed: 0.05
  action_mode: macro
  decision_interval: 2
  fov_deg: 90.0
  sensor_range: 10.0
  perception: fov
  belief_forget_s: 3.0
  history: 5
  gamma: 0.99
  reward_all_reached: 5.0
  reward_goal: 10.0
  reward_collision: -20.0
  discomfort_dist: 0.45
  discomfort_min_penalty: -5.0
  progress_weight: 2.0
model:
  extractor: st_transformer
  extractor_kwargs:
    arena_features: true
  centralized_critic: true
  critic_kwargs:
    local_extractor: st_transformer
  pi_layers:
  - 64
  vf_layers:
  - 64
  log_std_init: -0.5
  action_mean: disc
ppo:
  learning_rate: 0.00025
  lr_schedule: constant
  n_steps: 32
  n_epochs: 5
  minibatches: 8
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  separate_grad_clip: false
  active_masks: true
  gae_lambda: 0.95
  normalize_advantage: true
  semi_mdp_discount: true
  critic_warmup_env_steps: 50000
  target_kl: null
train:
  env_steps: 500000
  num_copies: 16
  num_cpus: 1
  vec_backend: supersuit
  seed: 0
  torch_threads: 1
  eval_every_env_steps: 50000
  eval_episodes: 64
  checkpoint_minutes: 5.0
  normalize_reward: true
  progress_bar: false
  compile: false
  init_actor_from: null
  keep_best: true
  imitate: scripted-macro
  imitate_episodes: 300
  imitate_epochs: 5
  imitate_lr: 0.001
  imitate_log_std: -1.2
