# CADRL trained with a single robot (CrowdNav trains CADRL with one robot) among 10 humans at 90°,
# otherwise exactly configs/cadrl_fov90_h10_r5.yaml. The network is pairwise, so the checkpoint
# drives teams of any size. A measurement, not a Table I row (README, "CADRL, retrained with a
# privileged teacher"): mrsan train configs/cadrl_fov90_h10_r1.yaml --out results/runs/cadrl_single_robot/train
name: cadrl_fov90_h10_r1
method: cadrl
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 1
  action_mode: direct   # CADRL outputs a velocity; it goes through the SPEC §2 dynamics
cadrl:
  gamma: 0.9
  mlp_dims: [150, 100, 100, 1]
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
  reward: crowdnav      # CrowdNav's crowd_sim reward (goal +1, collision -0.25, discomfort below 0.2 m)
  value_scale: 1.0
  log_interval: 10
  checkpoint_minutes: 3.0
  resume_refill_episodes: 10
  seed: 0
