name: samarl-srnn_fov360_h10_r5_s2
method: samarl-srnn
env:
  fov_deg: 360
  num_humans: 10
  num_robots: 5
