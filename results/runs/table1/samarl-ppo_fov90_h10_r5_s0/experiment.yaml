name: samarl-ppo_fov90_h10_r5_s0
method: samarl-ppo
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 5
model:
  extractor: st_transformer
  centralized_critic: false
train:
  env_steps: 10000000
  init_actor_from: results/runs/table1/samarl-ppo_fov90_h10_r3_s0/train/best
ppo:
  critic_warmup_env_steps: 50000
