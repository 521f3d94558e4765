# The 90° study (docs/study_90deg.md): bc-dagger5-only with every clone measured on 200 fresh
# training cases and the best one kept (train.imitate_keep_best; one more rollout measures the
# last refit), and each fit's step size decayed to 0 (train.imitate_lr_schedule: cosine). No PPO:
# final/ is the kept clone. Evaluate: mrsan eval --method samarl --checkpoint
# results/runs/study90/bc-dagger5-best/run/final --config results/runs/study90/bc-dagger5-best.yaml
name: bc_dagger5_best
method: samarl
env: {fov_deg: 90, num_humans: 10, num_robots: 3, macro_turn_zone: 0.2}
model: {extractor: st_transformer, extractor_kwargs: {arena_features: true}, centralized_critic: true,
        critic_kwargs: {local_extractor: st_transformer}}
ppo: {critic_warmup_env_steps: 5000}
train: {env_steps: 1000, eval_every_env_steps: 1000, eval_episodes: 64, imitate: scripted-macro,
        imitate_episodes: 200, imitate_epochs: 5, imitate_dagger: 5, imitate_keep_best: true,
        imitate_lr_schedule: cosine, progress_bar: false}
