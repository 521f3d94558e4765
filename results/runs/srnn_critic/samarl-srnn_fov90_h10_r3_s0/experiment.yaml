name: samarl-srnn_fov90_h10_r3_s0
method: samarl-srnn
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  extractor: srnn
  centralized_critic: true
  critic_kwargs:
    local_extractor: srnn
train:
  env_steps: 10000000
  init_actor_from: results/runs/srnn_critic/samarl-srnn_fov360_h5_r1_s0/train/best
ppo:
  critic_warmup_env_steps: 50000
