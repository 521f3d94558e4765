# The 90° 10&3 SAMARL policy (results/checkpoints/samarl_fov90_h10_r3.zip) put unchanged into
# a 90° 10&5 run: the critic warm-up outlasts the one-rollout budget, so the actor never
# trains and final/policy.zip is that policy with the five-robot observation layout.
# mrsan train results/runs/curriculum/zero_shot_fov90_h10_r5.yaml --out results/runs/curriculum/zero_shot_fov90_h10_r5
name: samarl_zero_shot_fov90_h10_r5
method: samarl
env: {fov_deg: 90, num_humans: 10, num_robots: 5}
model: {extractor: st_transformer, centralized_critic: true}
ppo: {critic_warmup_env_steps: 1000000}
train: {env_steps: 1, init_actor_from: results/checkpoints/samarl_fov90_h10_r3.zip, eval_episodes: 0,
        progress_bar: false}
