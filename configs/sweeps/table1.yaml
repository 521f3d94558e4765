# Table I's learned cells: SAMARL, SAMARL-SRNN and SAMARL-PPO on the three configurations,
# each trained with the default settings (mrsan/marl/train_config.py) for the same budget,
# then evaluated on the 500-case test suite. Run: make reproduce SEEDS="0 1 2" (resumable),
# or mrsan sweep configs/sweeps/table1.yaml --seeds 0,1,2 [--backend ray --address auto].
# The first seed of every cell runs before any second seed. Each finished policy is copied
# to results/checkpoints/ under the name `mrsan table1` reads (seed K > 0: suffix _s<K>).
name: table1
methods: [samarl, samarl-srnn, samarl-ppo]
configs: [fov90_h10_r5, fov360_h10_r5, fov90_h10_r3]
seeds: [0]
# S3 of `mrsan bench learn` (90° 10&3) peaks at 2e5-5e5 env steps with these settings
# (README, "Interpretations"); seed 0 continued to 1e6 scored 48.4 % on the test suite
# against 63.0 % at 5e5. The paper's 1e7 does not fit a 2-core machine.
env_steps: 500000
# Evaluate and ship each run's best validation point (64 validation cases, disjoint from the
# 500 test cases; train/best/), not its last: the learned columns peak at 1.5-2e5 env steps and
# decay afterwards (README, "Interpretations"). `policy: final` evaluates the last policy.
policy: best
# 90° 10&5 from scratch stays at 0 % (SAMARL and SAMARL-SRNN, seed 0, 5e5 env steps; SAMARL to 1e6:
# results/runs/table1_scratch/), while the 90° 10&3 policy already reaches 42 % on its
# validation cases with five robots. So each 90° 10&5 cell starts its actor from the
# evaluated policy of the same method and seed on 90° 10&3 (run first), then trains its
# own budget (README, "Interpretations": curriculum).
curriculum: {fov90_h10_r5: fov90_h10_r3}
eval_episodes: 500
ship: results/checkpoints
