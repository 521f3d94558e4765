# ORCA baseline (SPEC §6) on Table I configuration fov360_h10_r5 (FOV 360°, 10 humans, 5 robots).
#   mrsan eval --config configs/orca_fov360_h10_r5.yaml --out results/eval/orca_fov360_h10_r5
name: orca_fov360_h10_r5
method: orca
env:
  fov_deg: 360.0
  num_humans: 10
  num_robots: 5
eval:
  episodes: 500
  workers: 1
  suite: test
