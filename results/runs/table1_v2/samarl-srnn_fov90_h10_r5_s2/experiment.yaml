name: samarl-srnn_fov90_h10_r5_s2
method: samarl-srnn
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 5
  macro_turn_zone: 0.2
ppo:
  n_epochs: 3
  critic_warmup_env_steps: 50000
  bc_coef: 5.0
  lr_schedule: linear
model:
  extractor_kwargs:
    arena_features: true
train:
  imitate: scripted-macro
  imitate_episodes: 200
  imitate_dagger: 5
  imitate_keep_best: true
  imitate_lr_schedule: cosine
  imitate_log_std: -3.0
  init_actor_from: results/runs/table1_v2/samarl-srnn_fov90_h10_r3_s2/train/best
