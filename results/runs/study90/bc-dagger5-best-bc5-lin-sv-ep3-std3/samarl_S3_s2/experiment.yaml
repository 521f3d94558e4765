name: bench_samarl_S3_s2
method: samarl
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 3
  macro_turn_zone: 0.2
model:
  extractor: st_transformer
  centralized_critic: true
  critic_kwargs:
    local_extractor: actor
  extractor_kwargs:
    arena_features: true
ppo:
  critic_warmup_env_steps: 50000
  bc_coef: 5.0
  lr_schedule: linear
  n_epochs: 3
train:
  env_steps: 500000
  eval_every_env_steps: 50000
  eval_episodes: 64
  progress_bar: false
  seed: 2
  imitate: scripted-macro
  imitate_episodes: 200
  imitate_dagger: 5
  imitate_keep_best: true
  imitate_lr_schedule: cosine
  imitate_log_std: -3.0
