# ORCA baseline (SPEC §6) on Table I configuration fov90_h10_r3 (FOV 90°, 10 humans, 3 robots).
#   mrsan eval --config configs/orca_fov90_h10_r3.yaml --out results/eval/orca_fov90_h10_r3
name: orca_fov90_h10_r3
method: orca
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 3
eval:
  episodes: 500
  workers: 1
  suite: test
