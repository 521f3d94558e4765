name: bench_samarl_S3_s0
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
  gamma: 0.995
model:
  extractor: st_transformer
  centralized_critic: true
  critic_kwargs:
    local_extractor: st_transformer
ppo:
  critic_warmup_env_steps: 50000
train:
  env_steps: 500000
  eval_every_env_steps: 50000
  eval_episodes: 64
  progress_bar: false
  seed: 0
  init_actor_from: results/runs/table1/samarl_fov360_h5_r1_s0/train/best
