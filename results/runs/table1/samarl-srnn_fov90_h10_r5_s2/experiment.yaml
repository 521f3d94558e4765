name: samarl-srnn_fov90_h10_r5_s2
method: samarl-srnn
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 5
model:
  extractor: srnn
  centralized_critic: true
train:
  env_steps: 10000000
  init_actor_from: results/runs/table1/samarl-srnn_fov90_h10_r3_s2/train/best
ppo:
  critic_warmup_env_steps: 50000
