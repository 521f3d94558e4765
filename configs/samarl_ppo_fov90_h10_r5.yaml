# SAMARL-PPO: ST-transformer, PPO with shared parameters and a local critic.
# Table I column: FOV 90 deg, 10 humans & 5 robots. PPO settings: the `default`
# preset of mrsan/marl/train_config.py (`ppo: {preset: paper}` gives the paper's exact
# MAPPO settings); only what differs from them is written here. The model
# is what the method name picks (mrsan/table1_definition.py).
name: samarl_ppo_fov90_h10_r5
method: samarl-ppo
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 5
