name: samarl-ppo_fov90_h10_r3_s0
method: samarl-ppo
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  extractor: st_transformer
  centralized_critic: false
train:
  env_steps: 10000000
