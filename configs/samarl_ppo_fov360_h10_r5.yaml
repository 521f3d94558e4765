# SAMARL-PPO: ST-transformer, PPO with shared parameters and a local critic.
# Table I column: FOV 360 deg, 10 humans & 5 robots. MAPPO defaults (SPEC §6) live in
# mrsan/marl/train_config.py; only what differs from them is written here.
name: samarl_ppo_fov360_h10_r5
method: samarl-ppo
env:
  fov_deg: 360
  num_humans: 10
  num_robots: 5
model:
  extractor: st_transformer
  centralized_critic: false
train:
  env_steps: 10000000
