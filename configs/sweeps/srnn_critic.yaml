# SAMARL-SRNN with a critic built like SAMARL's (the fairness arm; README, "What we would change
# next"): the joint-state MLP critic plus, beside it, an SRNN of its own over the robot's local
# view, on 90° 10&3 with the Table I grid's protocol (S1 curriculum, 5e4 critic warm-up, 5e5
# env steps, best validation point). Compare with the grid's SAMARL-SRNN 90° 10&3 cells
# (results/runs/table1/samarl-srnn_fov90_h10_r3_s<K>: joint-state critic only), seed by seed.
# Run: mrsan sweep configs/sweeps/srnn_critic.yaml --seeds 0,1,2 --out results/runs/srnn_critic
# The S1 cells keep the joint-state critic (curriculum_set applies to the 90° 10&3 cells only),
# so with the same seed on the same CPU they retrain the grid's S1 policies.
name: srnn_critic
methods: [samarl-srnn]
configs: [fov90_h10_r3, fov360_h5_r1]
seeds: [0]
env_steps: 500000
budgets: {fov360_h5_r1: 100000}
policy: best
curriculum: {fov90_h10_r3: fov360_h5_r1}
curriculum_set:
  ppo.critic_warmup_env_steps: 50000
  model.critic_kwargs: {local_extractor: srnn}
eval_episodes: 500
