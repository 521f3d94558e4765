# The 90° study (docs/study_90deg.md): bc-dagger5-best at S4 (90° 10&5), seed 1. As the grid's
# curriculum, the actor starts from the same seed's S3 policy (here the kept S3 clone, results/runs/study90/bc-dagger5-best/run_s1/final);
# then behaviour cloning of scripted-macro on 200 training cases of 10&5 plus 5 DAgger rounds, the
# best clone kept. No PPO: final/ is the kept clone. Train: mrsan train <this file> --seed 1
# --out results/runs/study90/bc-dagger5-best-S4/run_s1
name: bc_dagger5_best_S4
method: samarl
env: {fov_deg: 90, num_humans: 10, num_robots: 5, macro_turn_zone: 0.2}
model: {extractor: st_transformer, extractor_kwargs: {arena_features: true}, centralized_critic: true,
        critic_kwargs: {local_extractor: st_transformer}}
ppo: {critic_warmup_env_steps: 5000}
train: {env_steps: 1000, eval_every_env_steps: 1000, eval_episodes: 64, imitate: scripted-macro,
        imitate_episodes: 200, imitate_epochs: 5, imitate_dagger: 5, imitate_keep_best: true,
        imitate_lr_schedule: cosine, progress_bar: false, init_actor_from: results/runs/study90/bc-dagger5-best/run_s1/final}
