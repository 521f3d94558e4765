# 90° 10&3 with a 10-decision-frame history (SPEC §4 pins L = 5): the test-suite config of
# the `curriculum-s1-history10` arm of `make study-s3` (README, "A longer history").
name: fov90_h10_r3_history10
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 3
  history: 10
