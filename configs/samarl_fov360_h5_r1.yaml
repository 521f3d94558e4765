# SAMARL on the first stage of the 90° columns' curriculum (`mrsan bench learn`'s S1: one robot,
# 5 humans, 360°; configs/sweeps/table1.yaml): 1e5 env steps, validated every 1e4. Its policy
# starts the actor of the method's 90° 10&3 cell (README, "Interpretations": curriculum).
# The model is what `method: samarl` picks (mrsan/table1_definition.py), without the critic
# setting of SAMARL's Table I columns: this stage has always trained the plain centralized critic.
name: samarl_fov360_h5_r1
method: samarl
env:
  fov_deg: 360
  num_humans: 5
  num_robots: 1
train:
  env_steps: 100000
  eval_every_env_steps: 10000
