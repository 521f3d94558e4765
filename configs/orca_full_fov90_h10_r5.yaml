# ORCA (full view), the privileged reference row (SPEC §6): robots see every agent within
# sensor range regardless of FOV (the orca-full method sets perception: full itself; the
# test cases are those of fov90_h10_r5).
#   mrsan eval --config configs/orca_full_fov90_h10_r5.yaml --out results/eval/orca-full_fov90_h10_r5
name: orca_full_fov90_h10_r5
method: orca-full
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 5
eval:
  episodes: 500
  workers: 1
  suite: test
