name: samarl_fov360_h10_r5_s0
method: samarl
env:
  fov_deg: 360
  num_humans: 10
  num_robots: 5
model:
  critic_kwargs:
    local_extractor: actor
ppo:
  n_epochs: 3
