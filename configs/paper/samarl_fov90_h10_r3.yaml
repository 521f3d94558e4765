# SAMARL with the paper's exact MAPPO settings (§V-A, SPEC §6): 5 epochs, one full-batch
# mini-batch per update, lr 5e-4, clip 0.2, entropy 0.01, SB3's joint gradient clipping,
# no active masks. The toolkit's defaults differ (README, "Interpretations"); this file
# keeps the paper's reachable: mrsan train configs/paper/samarl_fov90_h10_r3.yaml
name: samarl_paper_fov90_h10_r3
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:                  # the rest: what `method: samarl` picks (mrsan/table1_definition.py)
  action_mean: linear   # SB3's Gaussian head, as the paper's code (the toolkit bounds the mean)
ppo:
  preset: paper
train:
  env_steps: 10000000
