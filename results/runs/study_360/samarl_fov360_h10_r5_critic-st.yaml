# Study (issue 7): SAMARL on Table I's 360° 10&5 column with the critic of the S3 arm
# `curriculum-s1-critic-st` (the joint-state MLP plus its own ST-transformer over the robot's
# local view). Everything else is the grid cell's (results/runs/table1/samarl_fov360_h10_r5_s1:
# default settings, from scratch, 5e5 env steps, seed 1; 68.4 % on the test suite).
# Train: mrsan train results/runs/study_360/samarl_fov360_h10_r5_critic-st.yaml --seed 1
#        --env-steps 500000 --out results/runs/study_360/critic-st_s1 (resumable)
name: samarl_fov360_h10_r5_critic-st
method: samarl
env:
  fov_deg: 360
  num_humans: 10
  num_robots: 5
model:
  extractor: st_transformer
  centralized_critic: true
  critic_kwargs: {local_extractor: st_transformer}
train:
  env_steps: 500000
