name: samarl-ppo_fov360_h10_r5_s1
method: samarl-ppo
env:
  fov_deg: 360
  num_humans: 10
  num_robots: 5
ppo:
  n_epochs: 3
