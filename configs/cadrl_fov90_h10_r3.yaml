# CADRL (Chen et al. 2017, CrowdNav implementation) on the Table I column fov90_h10_r3.
# Train: mrsan train configs/cadrl_fov90_h10_r3.yaml  (or python -m baselines.cadrl_train ...)
# Numbers are CrowdNav's (policy.config, train.config) except the episode budgets, scaled
# down to about 15 min of one CPU core: il_episodes 3000 -> 1000, rl_episodes 10000 -> 600,
# epsilon_decay 4000 -> 240 (the same 40 % of training). CADRL learns CrowdNav's reward
# (reward: crowdnav); reward: env (SPEC §5, with value_scale: 20) scored 0 % success here.
name: cadrl_fov90_h10_r3
method: cadrl
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 3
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
  validation_interval: 60   # the best of 11 points (imitation network, every 60 RL episodes) on 64
  validation_episodes: 64   # validation cases is kept in best/, as for the learned methods
  log_interval: 10
  checkpoint_minutes: 3.0
  resume_refill_episodes: 10
  seed: 0
