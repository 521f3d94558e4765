# mrsan: one entry point for setup, tests and the paper's experiments.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: install test table1 heldout figures-v2 reproduce reproduce-v2 figures diagnose bench bench-learn study-s1 study-s3 study-90 study-360 study-srnn-critic finals demo clean-cache

install: $(STAMP)

# torch first, pinned to the CPU build these machines serve locally; then the project.
# pyrvo (RVO2 2.0.3 wheel) is the ORCA oracle for tests; its declared deps are not needed.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	-$(BIN)/python -m pip install -q --no-deps pyrvo
	touch $(STAMP)

test: install
	$(BIN)/python -m pytest -q

table1: install
	$(BIN)/mrsan table1

# Issue 28's held-out check: every learned row of Table I v2 (and the hand-written reference) on
# as many test cases beyond the 500 that the tables evaluate -> results/heldout/heldout.{md,json}
# (cached like table1's cells; run `make table1` first)
heldout: install
	$(BIN)/mrsan heldout $(sort $(wildcard results/eval/v2/samarl*)) $(sort $(wildcard results/eval/scripted_*))

# Figures of Table I's runs (paper Fig. 3: curves with seed bands per column; Fig. 4: one test
# case under the three learned methods), from the committed run folders and checkpoints.
CK := results/checkpoints
figures: install
	$(BIN)/mrsan plot curves results/runs/table1 --out results/figures/learning_curves_table1.png
	$(BIN)/mrsan plot curves results/runs/table1_v1 --out results/figures/learning_curves_table1_v1.png
	$(BIN)/mrsan plot trajectories --case test:0 --config configs/env/fov90_h10_r3.yaml \
	  --methods samarl-ppo,samarl-srnn,samarl --out results/figures/trajectories_learned_fov90_h10_r3_case0.png \
	  --checkpoints samarl-ppo=$(CK)/samarl_ppo_fov90_h10_r3.zip,samarl-srnn=$(CK)/samarl_srnn_fov90_h10_r3.zip,samarl=$(CK)/samarl_fov90_h10_r3.zip
	$(MAKE) --no-print-directory figures-v2

# Table I v2's figures: its curves (mean ± CI over the seeds trained so far) and, per column, test
# case 0 under the hand-written reference and every learned method whose v2 policy is shipped.
V2CK := results/checkpoints/v2
figures-v2: install
	$(BIN)/mrsan plot curves results/runs/table1_v2 --out results/figures/learning_curves_table1_v2.png
	@for c in fov90_h10_r3 fov90_h10_r5 fov360_h10_r5; do m=scripted; k=; \
	  for pair in samarl-ppo:samarl_ppo samarl-srnn:samarl_srnn samarl:samarl; do \
	    f=$(V2CK)/$${pair#*:}_$$c.zip; [ -f $$f ] || continue; m=$$m,$${pair%%:*}; k=$$k$${k:+,}$${pair%%:*}=$$f; done; \
	  echo "trajectories on $$c: $$m"; \
	  $(BIN)/mrsan plot trajectories --case test:0 --config configs/env/$$c.yaml --methods $$m \
	    $${k:+--checkpoints $$k} --out results/figures/trajectories_v2_$${c}_case0.png || exit 1; done

# Why SAMARL fails on 90° 10&3: every collision of the 500 test cases (the from-scratch policies
# of seeds 0 and 1 that docs/results.md's analysis is about; the 90° 10&5 one and the S1-curriculum
# 90° 10&3 one, seed 0 with the joint-state critic, were shipped until the critic-st cells
# replaced them and stay in their run folders).
JC := results/runs/table1_joint_critic
diagnose: install
	$(BIN)/mrsan diagnose collisions --method samarl --checkpoint results/runs/table1_v1/samarl_fov90_h10_r3_s0/train/final/policy.zip \
	  --config configs/env/fov90_h10_r3.yaml --out results/diagnostics/collisions_samarl_fov90_h10_r3.json
	$(BIN)/mrsan diagnose collisions --method samarl --checkpoint results/runs/samarl_fov90_h10_r3_s1/final/policy.zip \
	  --config configs/env/fov90_h10_r3.yaml --out results/diagnostics/collisions_samarl_fov90_h10_r3_s1.json
	$(BIN)/mrsan diagnose collisions --method samarl --checkpoint $(JC)/samarl_fov90_h10_r5_s0/train/best/policy.zip \
	  --config configs/env/fov90_h10_r5.yaml --out results/diagnostics/collisions_samarl_fov90_h10_r5.json
	$(BIN)/mrsan diagnose collisions --method samarl --checkpoint $(JC)/samarl_fov90_h10_r3_s0/train/best/policy.zip \
	  --config configs/env/fov90_h10_r3.yaml --out results/diagnostics/collisions_samarl_fov90_h10_r3_curriculum.json
	$(BIN)/mrsan diagnose collisions --method samarl --checkpoint $(CK)/samarl_fov90_h10_r3.zip \
	  --config configs/env/fov90_h10_r3.yaml --out results/diagnostics/collisions_samarl_fov90_h10_r3_critic_st.json
	$(BIN)/mrsan diagnose collisions --method samarl --checkpoint $(CK)/samarl_fov90_h10_r5.zip \
	  --config configs/env/fov90_h10_r5.yaml --out results/diagnostics/collisions_samarl_fov90_h10_r5_critic_st.json

# The last policy (end of the 5e5 budget) of every finished Table I grid cell on the same
# 500 test cases, beside the best validation point that Table I evaluates (docs/interpretations.md, "Best
# point or last policy"). Skips cells already evaluated; ~0.5-2 min per cell.
FINALS := results/runs/table1_final
finals: install
	@for d in results/runs/table1/*_fov90_h10_r[35]_s* results/runs/table1/*_fov360_h10_r5_s*; do c=$$(basename $$d); \
	  if [ -f $$d/done.json ] && [ ! -f $(FINALS)/$$c/summary.json ]; then \
	    m=$$($(BIN)/python -c "import json,sys; print(json.load(open(sys.argv[1]))['method'])" $$d/cell.json); \
	    $(BIN)/mrsan eval --method $$m --checkpoint $$d/train/final --config $$d/experiment.yaml \
	      --out $(FINALS)/$$c --no-progress || exit 1; fi; done

# Retrain everything behind Table I (hours to days on 2 cores; resumable: rerun to continue; the
# run tables' training minutes sum to about 10 h for seed 0 and 26 h for SEEDS="0 1 2", measured
# with other runs sharing the cores; the sweep runs one cell at a time on 2 cores):
# CADRL on the three columns, then the nine learned cells, first seed of every cell before any
# second seed. Finished policies land in results/checkpoints/, run folders in results/runs/,
# and every run's state, budget and wall time in results/runs/{cadrl,table1}/runs.md. README.md
# copies Table I and docs/results.md copies Table I and those tables; tests/test_readme.py fails
# until the new ones are copied in.
# On a cluster: add SWEEP_FLAGS="--backend ray --address auto" (docs/scaling.md, "Scaling out").
SEEDS ?= 0
reproduce: install
	$(BIN)/mrsan sweep configs/sweeps/cadrl.yaml --seeds "$(SEEDS)" --out results/runs/cadrl $(SWEEP_FLAGS)
	$(BIN)/mrsan sweep configs/sweeps/table1.yaml --seeds "$(SEEDS)" --out results/runs/table1 $(SWEEP_FLAGS)
	$(BIN)/mrsan sweep configs/sweeps/cadrl.yaml --out results/runs/cadrl --status > /dev/null
	$(BIN)/mrsan sweep configs/sweeps/table1.yaml --out results/runs/table1 --status > /dev/null
	$(BIN)/mrsan table1

# Table I v2 (issue 28): the learned cells on the 90° study's recipe (configs/sweeps/table1_v2.yaml),
# beside the strict grid above; resumable, one cell per core but one.
reproduce-v2: install
	$(BIN)/mrsan sweep configs/sweeps/table1_v2.yaml --seeds "$(SEEDS)" --out results/runs/table1_v2 $(SWEEP_FLAGS)
	$(BIN)/mrsan sweep configs/sweeps/table1_v2.yaml --out results/runs/table1_v2 --status > /dev/null

bench: install
	$(BIN)/mrsan bench env --json --out

# The learning ladder with the default settings (S1..S4, one seed each; hours on 2 cores).
bench-learn: install
	$(BIN)/mrsan bench learn --stages S1,S2,S3,S4 --out

# The settings study behind the defaults (docs/interpretations.md, "Interpretations"). Finished runs under
# runs/bench_learn/<label>/ are read back, so this reruns only what is missing. Arms marked
# `linear` were measured with SB3's unbounded Gaussian mean (before model.action_mean: disc).
L := $(BIN)/mrsan bench learn --stages S1 --out
LIN := --set model.action_mean=linear
study-s1: install
	$(L) --seeds 3 --label default
	$(L) --seeds 3 --label linear-mean $(LIN)
	$(L) --seeds 3 --label linear-mean --method samarl-srnn $(LIN)
	$(L) --seeds 3 --label linear-mean --method samarl-ppo $(LIN)
	$(L) --preset paper --label paper $(LIN)
	$(L) --seeds 3 --label mb8-lr5e-4-nomask --set ppo.learning_rate=5e-4 --set ppo.active_masks=false $(LIN)
	$(L) --seeds 3 --label mb8-lr5e-4-sepclip --set ppo.learning_rate=5e-4 --set ppo.separate_grad_clip=true $(LIN)
	$(L) --seeds 3 --label lr5e-4-linear --set ppo.learning_rate=5e-4 --set ppo.lr_schedule=linear $(LIN)
	$(L) --label mb4-lr5e-4 --set ppo.learning_rate=5e-4 --set ppo.minibatches=4 $(LIN)
	$(L) --label mb16-lr5e-4-sepclip --set ppo.learning_rate=5e-4 --set ppo.minibatches=16 --set ppo.separate_grad_clip=true $(LIN)
	$(L) --seeds 2 --label critic-scaled --set "model.critic_kwargs={position_scale: 0.2}" $(LIN)
# the joint-state critic plus its own ST-transformer over the robot's view (bounded mean, as S3's arm)
	$(L) --seeds 2 --label critic-st --set "model.critic_kwargs={local_extractor: st_transformer}"
	$(BIN)/mrsan bench learn --report

# 90 deg 10&3 (Table I column 1): the bounded waypoint mean (default) against SB3's, critic
# variants, the S1 curriculum and full view; 1-3 seeds per arm (25-45 min per run on one core).
# The test-suite numbers of docs/interpretations.md evaluate each run's best point with `mrsan eval --checkpoint
# runs/bench_learn/<label>/<run>/best` (full-view arms: results/runs/full_view_probe/fov90_h10_r3_full.yaml);
# results/runs/study_s3/<label>_s<K>_final evaluates .../final, the run's last policy, the same way.
S3 := $(BIN)/mrsan bench learn --stages S3 --out
FROM_S1 := --set train.init_actor_from=runs/bench_learn/default
WARMUP := --set ppo.critic_warmup_env_steps=50000
D64 := model.extractor_kwargs={d_model: 64, n_heads: 2}
study-s3: install
	$(S3) --seeds 2 --label default
	$(S3) --seeds 2 --label disc-ascritic --set "model.critic_kwargs={local_net_arch: [128]}"
	$(S3) --seeds 1 --label linear-mean $(LIN)
	$(S3) --seeds 1 --label lr-linear --set ppo.lr_schedule=linear
	$(S3) --seeds 1 --label critic-scaled --set "model.critic_kwargs={position_scale: 0.2}"
	$(S3) --seeds 1 --label target-kl-0.01 --set ppo.target_kl=0.01
	$(S3) --seeds 2 --label copies32 --set train.num_copies=32
# the S1 curriculum: S1 policies first (seed 0, not written to learn.json), then S3 from them
	$(BIN)/mrsan bench learn --stages S1 --seeds 1 --label default
	$(BIN)/mrsan bench learn --stages S1 --seeds 1 --method samarl-ppo --label default
	$(S3) --seeds 3 --label curriculum-s1 $(FROM_S1)/samarl_S1_s0/best $(WARMUP)
	$(S3) --seeds 2 --method samarl-ppo --label curriculum-s1 $(FROM_S1)/samarl-ppo_S1_s0/best $(WARMUP)
# with the S1 curriculum: an agent-specific critic on arena-scaled positions; SAMARL with full view
	$(S3) --seeds 2 --label curriculum-s1-critic-as-scaled $(FROM_S1)/samarl_S1_s0/best $(WARMUP) \
	  --set "model.critic_kwargs={local_net_arch: [128], position_scale: 0.2}"
	$(S3) --seeds 2 --label curriculum-s1-full-view $(FROM_S1)/samarl_S1_s0/best $(WARMUP) --set env.perception=full
	$(S3) --seeds 1 --label curriculum-full-view $(WARMUP) \
	  --set train.init_actor_from=runs/bench_learn/curriculum-s1-full-view/samarl_S3_s0/best
# with the S1 curriculum, each from its own S1 policy: a wider transformer (d_model 64, 2 heads);
# a 10-frame history (SPEC: 5; evidence for an env change, not a default)
	$(BIN)/mrsan bench learn --stages S1 --seeds 1 --label st-d64h2 --set "$(D64)"
	$(S3) --seeds 1 --label curriculum-s1-d64h2 --set "$(D64)" $(WARMUP) \
	  --set train.init_actor_from=runs/bench_learn/st-d64h2/samarl_S1_s0/best
	$(BIN)/mrsan bench learn --stages S1 --seeds 1 --label history10 --set env.history=10
	$(S3) --seeds 1 --label curriculum-s1-history10 --set env.history=10 $(WARMUP) \
	  --set train.init_actor_from=runs/bench_learn/history10/samarl_S1_s0/best
# the joint-state critic plus its own ST-transformer over the robot's view (SAMARL-PPO's critic + global)
	$(S3) --seeds 3 --label curriculum-s1-critic-st $(FROM_S1)/samarl_S1_s0/best $(WARMUP) \
	  --set "model.critic_kwargs={local_extractor: st_transformer}"
	$(BIN)/mrsan bench learn --report --only default,disc-ascritic,linear-mean,lr-linear,critic-scaled,target-kl-0.01,copies32,curriculum-s1,curriculum-s1-critic-as-scaled,curriculum-s1-full-view,curriculum-full-view,curriculum-s1-d64h2,curriculum-s1-history10,curriculum-s1-critic-st

# The fairness arm for SAMARL-SRNN (docs/results.md, "What we would change next"): its 90 deg 10&3 cells
# with a critic like SAMARL's (joint state + an SRNN of its own over the robot's view), the grid's
# protocol, three seeds (~1 h of one core each); compare with results/runs/table1/samarl-srnn_fov90_h10_r3_s<K>.
study-srnn-critic: install
	$(BIN)/mrsan sweep configs/sweeps/srnn_critic.yaml --seeds 0,1,2 --out results/runs/srnn_critic
	$(BIN)/mrsan sweep configs/sweeps/srnn_critic.yaml --out results/runs/srnn_critic --status

# 360 deg 10&5 (Table I column 3): SAMARL with the critic-st critic, seeds 1 and 0, against the
# joint-critic grid cells results/runs/table1_joint_critic/samarl_fov360_h10_r5_s<K> (same settings and seed, default
# critic). Resumable; 1-2 h of one core per seed. Evaluates the best validation point and the
# last policy on the 500 test cases.
STUDY360 := results/runs/study_360
SEEDS360 ?= 1 0
study-360: install
	@for s in $(SEEDS360); do \
	  $(BIN)/mrsan train $(STUDY360)/samarl_fov360_h10_r5_critic-st.yaml --seed $$s --env-steps 500000 \
	    --out $(STUDY360)/critic-st_s$$s --no-progress && \
	  $(BIN)/mrsan eval --method samarl --config $(STUDY360)/samarl_fov360_h10_r5_critic-st.yaml \
	    --checkpoint $(STUDY360)/critic-st_s$$s/best --out $(STUDY360)/critic-st_s$${s}_eval --no-progress && \
	  $(BIN)/mrsan eval --method samarl --config $(STUDY360)/samarl_fov360_h10_r5_critic-st.yaml \
	    --checkpoint $(STUDY360)/critic-st_s$$s/final --out $(STUDY360)/critic-st_s$${s}_final_eval --no-progress \
	  || exit 1; done

# The 90 deg study (issue 27; docs/study_90deg.md). The hand-written FOV-limited reference on the
# three test suites; then arms on S3 with the grid's protocol (90 deg 10&3, 5e5 env steps, critic
# warm-up 5e4, the Table I SAMARL model), each run's best validation point and last policy on the
# 500 test cases, and the behaviour diagnostics. Resumable: finished runs and evaluations are read
# back, not redone. ~1 h of one core per run. The probes bc-arena and bc-arena-zone were stopped
# early by hand (their folders keep the curves and the policy at 0 env steps; docs/study_90deg.md).
ST90 := results/runs/study90
S90 := $(BIN)/mrsan bench learn --stages S3 --runs $(ST90) --out results/bench/study90.json \
  --set ppo.critic_warmup_env_steps=50000 --set "model.critic_kwargs={local_extractor: st_transformer}"
ARENA := --set "model.extractor_kwargs={arena_features: true}"
BC := --set train.imitate=scripted-macro
ZONE := --set env.macro_turn_zone=0.2
# the kept DAgger clone: 200 demonstration episodes, 5 DAgger rounds, every clone measured and the best kept
BEST_CLONE := --set train.imitate_episodes=200 --set train.imitate_dagger=5 --set train.imitate_keep_best=true \
  --set train.imitate_lr_schedule=cosine
# PPO on the kept clone: the behaviour-cloning anchor, exploration log-std -2, the learning rate decayed to 0
RECIPE90 := --set ppo.bc_coef=5.0 --set train.imitate_log_std=-2.0 --set ppo.lr_schedule=linear
# S4 (90 deg 10&5) of that recipe: the actor from the same seed's S3 best point, cloned again on 10&5, then PPO
SEEDS_S4 ?= 0
# the recipe with the critic reading the actor's features, 3 epochs and exploration log-std -3, and its S4 seeds
# here; its S4 seeds 1 and 2 are the v2 grid's SAMARL 90 deg 10&5 cells (the same recipe, from the grid's 10&3
# cells, which rerun this arm's S3 seeds; seed 0's best policy came out byte-identical to this arm's S4 s0)
SV3STD3 := --set "model.critic_kwargs={local_extractor: actor}" --set ppo.n_epochs=3 --set train.imitate_log_std=-3.0
SEEDS_S4_SV3 ?= 0
V2RUNS := results/runs/table1_v2
study-90: install
	@for c in fov90_h10_r3 fov90_h10_r5 fov360_h10_r5; do [ -f $(ST90)/scripted_$$c/summary.json ] || \
	  $(BIN)/mrsan eval --method scripted --config configs/env/$$c.yaml --out $(ST90)/scripted_$$c --no-progress || exit 1; done
	$(S90) --seeds 1 --label gamma995 --set env.gamma=0.995 \
	  --set train.init_actor_from=results/runs/table1/samarl_fov360_h5_r1_s0/train/best
	$(S90) --seeds 2 --label bc-dagger $(ARENA) $(BC) $(ZONE) --set train.imitate_episodes=200 --set train.imitate_dagger=2
	$(S90) --seeds 1 --label bc-dagger-bc1-adamfix $(ARENA) $(BC) $(ZONE) --set train.imitate_episodes=200 \
	  --set train.imitate_dagger=2 --set ppo.bc_coef=1.0
	$(S90) --seeds 1 --label bc-dagger5-bc1 $(ARENA) $(BC) $(ZONE) --set train.imitate_episodes=200 \
	  --set train.imitate_dagger=5 --set ppo.bc_coef=1.0
	$(S90) --seeds 1 --label bc-dagger5-best-bc5 $(ARENA) $(BC) $(ZONE) --set train.imitate_episodes=200 \
	  --set train.imitate_dagger=5 --set train.imitate_keep_best=true --set train.imitate_lr_schedule=cosine \
	  --set ppo.bc_coef=5.0 --set train.imitate_log_std=-2.0
	$(S90) --seeds 3 --label bc-dagger5-best-bc5-lin $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) --set ppo.bc_coef=5.0 \
	  --set train.imitate_log_std=-2.0 --set ppo.lr_schedule=linear
	$(S90) --seeds 1 --label bc-dagger5-best-bc5-potential $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) --set ppo.bc_coef=5.0 \
	  --set train.imitate_log_std=-2.0 --set env.progress_shaping=potential
	$(S90) --seeds 1 --label bc-dagger5-best-bc5-lin-belief $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) $(RECIPE90) --set env.perception=belief
	$(S90) --seeds 1 --first-seed 2 --label bc-dagger5-best-bc5-lin-std3 $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) $(RECIPE90) \
	  --set train.imitate_log_std=-3.0
	$(S90) --seeds 1 --label bc-dagger5-best-bc5-lin-sv-ep3 $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) $(RECIPE90) \
	  --set "model.critic_kwargs={local_extractor: actor}" --set ppo.n_epochs=3
	$(S90) --seeds 3 --label bc-dagger5-best-bc5-lin-sv-ep3-std3 $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) $(RECIPE90) $(SV3STD3)
	@for k in $(SEEDS_S4); do $(S90) --stages S4 --seeds 1 --first-seed $$k --label bc-dagger5-best-bc5-lin $(ARENA) $(BC) $(ZONE) \
	  $(BEST_CLONE) $(RECIPE90) --set train.init_actor_from=$(ST90)/bc-dagger5-best-bc5-lin/samarl_S3_s$$k/best || exit 1; done
	@for k in $(SEEDS_S4_SV3); do $(S90) --stages S4 --seeds 1 --first-seed $$k --label bc-dagger5-best-bc5-lin-sv-ep3-std3 \
	  $(ARENA) $(BC) $(ZONE) $(BEST_CLONE) $(RECIPE90) $(SV3STD3) \
	  --set train.init_actor_from=$(ST90)/bc-dagger5-best-bc5-lin-sv-ep3-std3/samarl_S3_s$$k/best || exit 1; done
	@[ -f $(ST90)/bc-dagger5-only/run/final/policy.zip ] || $(BIN)/mrsan train $(ST90)/bc-dagger5-only.yaml --out $(ST90)/bc-dagger5-only/run
	@[ -f $(ST90)/bc-dagger5-only/eval_final/summary.json ] || $(BIN)/mrsan eval --method samarl --no-progress \
	  --checkpoint $(ST90)/bc-dagger5-only/run/final --config $(ST90)/bc-dagger5-only.yaml --out $(ST90)/bc-dagger5-only/eval_final
	@[ -f $(ST90)/bc-dagger5-only/behaviour.json ] || $(BIN)/mrsan diagnose behaviour --method samarl --episodes 500 \
	  --checkpoint $(ST90)/bc-dagger5-only/run/final --config $(ST90)/bc-dagger5-only.yaml --out $(ST90)/bc-dagger5-only/behaviour.json
	@for k in 1 2; do D=$(ST90)/bc-dagger5-only; \
	  [ -f $$D/run_s$$k/final/policy.zip ] || $(BIN)/mrsan train $(ST90)/bc-dagger5-only.yaml --seed $$k --out $$D/run_s$$k || exit 1; \
	  [ -f $$D/eval_final_s$$k/summary.json ] || $(BIN)/mrsan eval --method samarl --no-progress --checkpoint $$D/run_s$$k/final \
	    --config $(ST90)/bc-dagger5-only.yaml --out $$D/eval_final_s$$k || exit 1; done
	@for k in 0 1 2; do D=$(ST90)/bc-dagger5-best; R=$$D/run$$( [ $$k = 0 ] || echo _s$$k ); E=$$D/eval_final$$( [ $$k = 0 ] || echo _s$$k ); \
	  [ -f $$R/final/policy.zip ] || $(BIN)/mrsan train $$D.yaml --seed $$k --out $$R || exit 1; \
	  [ -f $$E/summary.json ] || $(BIN)/mrsan eval --method samarl --no-progress --checkpoint $$R/final \
	    --config $$D.yaml --out $$E || exit 1; \
	  [ -f $$E/behaviour.json ] || $(BIN)/mrsan diagnose behaviour --method samarl --episodes 500 \
	    --checkpoint $$R/final --config $$D.yaml --out $$E/behaviour.json || exit 1; done
	@for k in 0 1 2; do D=$(ST90)/bc-dagger5-best-S4; C=$(ST90)/bc-dagger5-best-S4_s$$k.yaml; \
	  [ -f $$D/run_s$$k/final/policy.zip ] || $(BIN)/mrsan train $$C --seed $$k --out $$D/run_s$$k || exit 1; \
	  [ -f $$D/eval_final_s$$k/summary.json ] || $(BIN)/mrsan eval --method samarl --no-progress \
	    --checkpoint $$D/run_s$$k/final --config $$C --out $$D/eval_final_s$$k || exit 1; \
	  [ -f $$D/eval_final_s$$k/behaviour.json ] || $(BIN)/mrsan diagnose behaviour --method samarl --episodes 500 \
	    --checkpoint $$D/run_s$$k/final --config $$C --out $$D/eval_final_s$$k/behaviour.json || exit 1; done
	@[ -f $(ST90)/bc-dagger-only/run/final/policy.zip ] || $(BIN)/mrsan train $(ST90)/bc-dagger-only.yaml --out $(ST90)/bc-dagger-only/run
	@[ -f $(ST90)/bc-dagger-only/eval_final/summary.json ] || $(BIN)/mrsan eval --method samarl --no-progress \
	  --checkpoint $(ST90)/bc-dagger-only/run/final --config $(ST90)/bc-dagger-only.yaml --out $(ST90)/bc-dagger-only/eval_final
	@[ -f $(ST90)/bc-dagger-only/behaviour.json ] || $(BIN)/mrsan diagnose behaviour --method samarl --episodes 500 \
	  --checkpoint $(ST90)/bc-dagger-only/run/final --config $(ST90)/bc-dagger-only.yaml --out $(ST90)/bc-dagger-only/behaviour.json
	@for d in $(ST90)/*/samarl_S3_s*; do for p in best final; do [ -f $$d/eval_$$p/summary.json ] || [ ! -d $$d/$$p ] || \
	  $(BIN)/mrsan eval --method samarl --checkpoint $$d/$$p --config $$d/experiment.yaml --out $$d/eval_$$p --no-progress \
	  || exit 1; done; done
	$(BIN)/mrsan diagnose behaviour --method scripted --config configs/env/fov90_h10_r3.yaml --episodes 500 \
	  --out results/diagnostics/behaviour_scripted_fov90_h10_r3.json
	$(BIN)/mrsan diagnose behaviour --method samarl --checkpoint $(CK)/samarl_fov90_h10_r3.zip \
	  --config configs/env/fov90_h10_r3.yaml --episodes 500 --out results/diagnostics/behaviour_samarl_fov90_h10_r3.json
	$(BIN)/mrsan plot curves --out results/figures/study90_s3_curves.png $(foreach s,0 1 2,fov=results/runs/table1/samarl_fov90_h10_r3_s$(s)/train) \
	  gamma995=$(ST90)/gamma995/samarl_S3_s0 bc-dagger-s0=$(ST90)/bc-dagger/samarl_S3_s0 bc-dagger-s1=$(ST90)/bc-dagger/samarl_S3_s1 \
	  bc-arena=$(ST90)/bc-arena/samarl_S3_s0 bc-arena-zone=$(ST90)/bc-arena-zone/samarl_S3_s0 \
	  bc-dagger-bc1=$(ST90)/bc-dagger-bc1/samarl_S3_s0 bc-dagger-bc1-adamfix=$(ST90)/bc-dagger-bc1-adamfix/samarl_S3_s0 \
	  bc-dagger5-bc1=$(ST90)/bc-dagger5-bc1/samarl_S3_s0 bc-dagger5-best-bc5=$(ST90)/bc-dagger5-best-bc5/samarl_S3_s0
	$(BIN)/mrsan plot curves --out results/figures/study90_s3_ppo_curves.png $(foreach s,0 1 2,fov=results/runs/table1/samarl_fov90_h10_r3_s$(s)/train) \
	  bc-dagger5-best-bc5=$(ST90)/bc-dagger5-best-bc5/samarl_S3_s0 \
	  $(foreach s,0 1 2,bc-dagger5-best-bc5-lin=$(ST90)/bc-dagger5-best-bc5-lin/samarl_S3_s$(s)) \
	  bc-dagger5-best-bc5-potential=$(ST90)/bc-dagger5-best-bc5-potential/samarl_S3_s0 \
	  bc-dagger5-best-bc5-lin-belief=$(ST90)/bc-dagger5-best-bc5-lin-belief/samarl_S3_s0 \
	  bc-dagger5-best-bc5-lin-std3=$(ST90)/bc-dagger5-best-bc5-lin-std3/samarl_S3_s2 \
	  bc-dagger5-best-bc5-lin-sv-ep3=$(ST90)/bc-dagger5-best-bc5-lin-sv-ep3/samarl_S3_s0 \
	  $(foreach s,0 1 2,bc-dagger5-best-bc5-lin-sv-ep3-std3=$(ST90)/bc-dagger5-best-bc5-lin-sv-ep3-std3/samarl_S3_s$(s))
	$(BIN)/mrsan plot curves --out results/figures/study90_s4_curves.png $(foreach s,0 1 2,fov=results/runs/table1/samarl_fov90_h10_r5_s$(s)/train) \
	  $(foreach s,$(SEEDS_S4),bc-dagger5-best-bc5-lin=$(ST90)/bc-dagger5-best-bc5-lin/samarl_S4_s$(s)) \
	  $(foreach s,$(SEEDS_S4_SV3),bc-dagger5-best-bc5-lin-sv-ep3-std3=$(ST90)/bc-dagger5-best-bc5-lin-sv-ep3-std3/samarl_S4_s$(s)) \
	  $(foreach s,1 2,bc-dagger5-best-bc5-lin-sv-ep3-std3=$(V2RUNS)/samarl_fov90_h10_r5_s$(s)/train)
	$(BIN)/mrsan bench learn --report --out results/bench/study90.json

demo: install
	$(BIN)/mrsan render --seed 0 --out results/figures/demo.gif

# numba's cache is keyed by the kernels' sources (mrsan/numba_cache.py), so an edit never runs
# stale machine code; this removes the folders of older sources (and the bytecode caches).
clean-cache:
	find mrsan baselines -name '__pycache__' -type d -prune -exec rm -rf {} +
	rm -rf .numba_cache
