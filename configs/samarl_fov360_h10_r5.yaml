# SAMARL: ST-transformer actor, MAPPO with a centralized critic on `global`.
# Table I column: FOV 360 deg, 10 humans & 5 robots. PPO settings: the `default`
# preset of mrsan/marl/train_config.py (`ppo: {preset: paper}` gives the paper's exact
# MAPPO settings); only what differs from them is written here.
name: samarl_fov360_h10_r5
method: samarl
env:
  fov_deg: 360
  num_humans: 10
  num_robots: 5
model:
  # The rest of the model is what `method: samarl` picks (ST-transformer actor, centralized
  # critic; mrsan/table1_definition.py). On Table I's columns the critic also reads the robot's
  # own view through an ST-transformer of its own (README, Interpretations: "A centralized
  # critic that also reads the robot's own view").
  critic_kwargs: {local_extractor: st_transformer}
