# CADRL on Table I's three configurations: imitation of a privileged (full-view) ORCA
# demonstrator, then deep V-learning on the robot's own FOV observations (configs/cadrl_*.yaml;
# about 15 min of one core each). Its budget is the experiment files' own (episodes).
name: cadrl
methods: [cadrl]
configs: [fov90_h10_r3, fov90_h10_r5, fov360_h10_r5]
seeds: [0]
eval_episodes: 500
ship: results/checkpoints
