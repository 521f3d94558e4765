# Table I configuration: FOV 90°, 10 humans, 3 robots (SPEC §7). Every other env key is
# the EnvConfig default. Usable as any method's --config:
#   mrsan eval --method orca --config configs/env/fov90_h10_r3.yaml --out results/eval/orca_fov90_h10_r3
name: fov90_h10_r3
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 3
