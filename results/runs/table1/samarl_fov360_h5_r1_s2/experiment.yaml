name: samarl_fov360_h5_r1_s2
method: samarl
env:
  fov_deg: 360
  num_humans: 5
  num_robots: 1
model:
  extractor: st_transformer
  centralized_critic: true
train:
  env_steps: 100000
  eval_every_env_steps: 10000
