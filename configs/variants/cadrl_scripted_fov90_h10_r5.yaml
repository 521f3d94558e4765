# CADRL on Table I's 90 deg 10&5 column with the hand-written FOV-limited policy
# (baselines/scripted.py, the v2 grid's demonstrator) as its imitation teacher instead of
# full-view ORCA (issue 28: can CADRL learn more from the teacher the v2 learned rows clone?).
# 200 teacher episodes fill the 100,000-state replay memory. The imitation network alone:
#   python -m baselines.cadrl_train configs/variants/cadrl_scripted_fov90_h10_r5.yaml --episodes 0
# Everything else is configs/cadrl_fov90_h10_r5.yaml's (docs/results.md, CADRL).
name: cadrl_scripted_fov90_h10_r5
method: cadrl
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 5
  action_mode: direct   # CADRL outputs a velocity; it goes through the SPEC §2 dynamics
cadrl:
  gamma: 0.9
  mlp_dims: [150, 100, 100, 1]
  speed_samples: 5
  rotation_samples: 16
  il_episodes: 200
  il_demonstrator: scripted   # the hand-written policy on its own view and memory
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
