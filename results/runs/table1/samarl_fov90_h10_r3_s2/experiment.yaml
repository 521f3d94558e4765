name: samarl_fov90_h10_r3_s2
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  extractor: st_transformer
  centralized_critic: true
  critic_kwargs:
    local_extractor: st_transformer
train:
  env_steps: 10000000
  init_actor_from: results/runs/table1/samarl_fov360_h5_r1_s2/train/best
ppo:
  critic_warmup_env_steps: 50000
