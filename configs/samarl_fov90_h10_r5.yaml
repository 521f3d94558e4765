# SAMARL: ST-transformer actor, MAPPO with a centralized critic on `global`.
# Table I column: FOV 90 deg, 10 humans & 5 robots. MAPPO defaults (SPEC §6) live in
# mrsan/marl/train_config.py; only what differs from them is written here.
name: samarl_fov90_h10_r5
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 5
model:
  extractor: st_transformer
  centralized_critic: true
train:
  env_steps: 10000000
