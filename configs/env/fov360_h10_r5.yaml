# Table I configuration: FOV 360°, 10 humans, 5 robots (SPEC §7). Every other env key is
# the EnvConfig default. Usable as any method's --config:
#   mrsan eval --method orca --config configs/env/fov360_h10_r5.yaml --out results/eval/orca_fov360_h10_r5
name: fov360_h10_r5
env:
  fov_deg: 360.0
  num_humans: 10
  num_robots: 5
