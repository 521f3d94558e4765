# SAMARL on Table I's 90 deg 10&3 column, its critic reading the actor's view features
# (detached) instead of running an ST-transformer of its own over the same view (issue 29,
# docs/benchmarks.md): `mrsan bench profile --config` this file beside
# configs/samarl_fov90_h10_r3.yaml. Everything else is that file's.
name: samarl_fov90_h10_r3_shared_view
method: samarl
env:
  fov_deg: 90
  num_humans: 10
  num_robots: 3
model:
  critic_kwargs: {local_extractor: actor}
