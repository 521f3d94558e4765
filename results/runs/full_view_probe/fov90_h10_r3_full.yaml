# 90° 10&3 with privileged perception (every agent within sensor range is seen, whatever
# the FOV): run a policy trained on the FOV view with full view, to measure how much of
# its failure is what it cannot see (README, "Why SAMARL still fails").
name: fov90_h10_r3_full
env:
  fov_deg: 90.0
  num_humans: 10
  num_robots: 3
  perception: full
