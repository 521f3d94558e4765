# Table I v2 (issue 28): the learned cells retrained once on the recipe the 90° study settled
# (docs/study_90deg.md, §5), beside the strict grid of configs/sweeps/table1.yaml, whose runs
# (results/runs/table1/) and table stay as they are. Run: make reproduce-v2 SEEDS="0 1 2"
# (resumable), or mrsan sweep configs/sweeps/table1_v2.yaml --seeds 0,1,2 --out results/runs/table1_v2.
# The first seed of every cell runs before any second seed. Each finished policy is copied to
# results/checkpoints/v2/ under the name `mrsan table1` reads (seed K > 0: suffix _s<K>).
name: table1_v2
methods: [samarl, samarl-srnn, samarl-ppo]
configs: [fov90_h10_r3, fov90_h10_r5, fov360_h10_r5]
seeds: [0]
env_steps: 500000
policy: best
eval_episodes: 500
ship: results/checkpoints/v2
# Every cell trained here (the 90° columns; the 360° column is reused, below): PPO runs 3 epochs
# over each rollout instead of 5 (issue 29: 1.4x faster for SAMARL; the same PPO settings for
# every method).
set:
  ppo.n_epochs: 3
# SAMARL's centralized critic reads the actor's view features (detached) instead of running an
# ST-transformer of its own over the same view (issue 29: 1.9x faster).
method_set:
  samarl:
    model.critic_kwargs: {local_extractor: actor}
# The 90° columns: the actor is first cloned from the hand-written FOV-limited policy
# (baselines/scripted.py, its macro-actions; 200 demonstration episodes + 5 DAgger rounds,
# the best clone on its own cases kept), with the arena centre in the robot's self features;
# then PPO with a behaviour-cloning term on the demonstrations (coefficient 5), exploration
# log-std -3 and the learning rate decayed linearly to 0 at the end of the budget; the critic
# trains alone for the first 5e4 env steps (the actor is not in the optimizer meanwhile).
# The 360° column keeps the strict grid's pure RL from scratch (the hand-written policy reaches
# 78.4 % there, the strict grid's SAMARL 86.5 %).
config_set:
  fov90_h10_r3: &demonstrations
    ppo.critic_warmup_env_steps: 50000
    env.macro_turn_zone: 0.2
    model.extractor_kwargs: {arena_features: true}
    train.imitate: scripted-macro
    train.imitate_episodes: 200
    train.imitate_dagger: 5
    train.imitate_keep_best: true
    train.imitate_lr_schedule: cosine
    train.imitate_log_std: -3.0
    ppo.bc_coef: 5.0
    ppo.lr_schedule: linear
  fov90_h10_r5: *demonstrations
# 90° 10&5 starts its actor from the same method and seed's evaluated 90° 10&3 policy, then is
# cloned again on 10&5 cases and trained as above (the study's S4).
curriculum: {fov90_h10_r5: fov90_h10_r3}
# The 360° column is the strict grid's: there the study changed nothing, and the two speed settings
# above cost learning from scratch (3 seeds with them: SAMARL 80.9 against 86.5 %, SRNN 49.6 against
# 79.9 %; docs/results.md, "Table I v2"), so its cells take the strict grid's done training runs
# of the same experiment (copied into this sweep, evaluated here). Those 3-epoch runs are kept in
# results/runs/table1_v2_360_ep3/.
reuse:
  fov360_h10_r5: {grid: configs/sweeps/table1.yaml, runs: results/runs/table1}
