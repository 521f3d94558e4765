# SAMARL: ST-transformer actor, MAPPO with a centralized critic on `global`.
# Table I column: FOV 90 deg, 10 humans & 3 robots. PPO settings: the `default`
# preset of mrsan/marl/train_config.py (`ppo: {preset: paper}` gives the paper's exact
# MAPPO settings); only what differs from them is written here.
name: samarl_fov90_h10_r3
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  # The rest of the model is what `method: samarl` picks (ST-transformer actor, centralized
  # critic; mrsan/table1_definition.py). On Table I's columns the critic also reads the robot's
  # own view through an ST-transformer of its own (README, Interpretations: "A centralized
  # critic that also reads the robot's own view").
  critic_kwargs: {local_extractor: st_transformer}
