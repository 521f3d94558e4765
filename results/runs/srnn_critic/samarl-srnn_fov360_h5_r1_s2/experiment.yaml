name: samarl-srnn_fov360_h5_r1_s2
method: samarl-srnn
env:
  fov_deg: 360
  num_humans: 5
  num_robots: 1
model:
  extractor: srnn
  centralized_critic: true
train:
  env_steps: 100000
  eval_every_env_steps: 10000
