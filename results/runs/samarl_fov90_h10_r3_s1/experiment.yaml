name: bench_samarl_S3_s1
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  extractor: st_transformer
  centralized_critic: true
ppo: {}
train:
  env_steps: 500000
  eval_every_env_steps: 50000
  eval_episodes: 64
  progress_bar: false
  seed: 1
