name: samarl-srnn_fov90_h10_r3_s0
method: samarl-srnn
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  extractor: srnn
  centralized_critic: true
train:
  env_steps: 10000000
