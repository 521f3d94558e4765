name: cadrl_fov90_h10_r5_s0
method: cadrl
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 5
  action_mode: direct
cadrl:
  gamma: 0.9
  mlp_dims:
  - 150
  - 100
  - 100
  - 1
  speed_samples: 5
  rotation_samples: 16
  il_episodes: 1000
  il_epochs: 50
  il_learning_rate: 0.01
  il_safety_space: 0.15
  rl_episodes: 600
  rl_learning_rate: 0.001
  momentum: 0.9
  batch_size: 100
  train_batches: 100
  sample_episodes: 1
  target_update_interval: 50
  capacity: 100000
  epsilon_start: 0.5
  epsilon_end: 0.1
  epsilon_decay: 240
  reward: crowdnav
  value_scale: 1.0
  log_interval: 10
  checkpoint_minutes: 3.0
  resume_refill_episodes: 10
  seed: 0
