# The 90° study (docs/study_90deg.md): the bc-dagger-only arm with 5 DAgger rounds instead of 2. Behaviour
# cloning of scripted-macro on 200 training cases plus 5 DAgger rounds, arena features, the
# 0.2 turn zone; then one rollout with the actor frozen (critic warm-up longer than the
# budget), so final/ is the cloned actor. Evaluate: mrsan eval --method samarl --checkpoint
# results/runs/study90/bc-dagger5-only/run/final --config results/runs/study90/bc-dagger5-only.yaml
name: bc_dagger5_only
method: samarl
env: {fov_deg: 90, num_humans: 10, num_robots: 3, macro_turn_zone: 0.2}
model: {extractor: st_transformer, extractor_kwargs: {arena_features: true}, centralized_critic: true,
        critic_kwargs: {local_extractor: st_transformer}}
ppo: {critic_warmup_env_steps: 5000}
train: {env_steps: 1000, eval_every_env_steps: 1000, eval_episodes: 64, imitate: scripted-macro,
        imitate_episodes: 200, imitate_epochs: 5, imitate_dagger: 5, progress_bar: false}
