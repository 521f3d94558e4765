"""``mrsan render``: play one episode (random actions, or any registered method) and save a GIF."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0, help="test-case seed")
    p.add_argument("--out", default="results/figures/demo.gif", help="GIF path")
    p.add_argument("--config", help="experiment YAML whose env section to use (default: env defaults)")
    p.add_argument("--method", default="random",
                   help="'random' (uniform random actions) or a registered method name")
    p.add_argument("--checkpoint", help="checkpoint for a learned method")
    p.add_argument("--fps", type=int, default=8)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env config overrides, e.g. --set num_robots=5 fov_deg=360")


def parse_overrides(items: list[str]) -> dict:
    import yaml

    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"override {item!r} must look like KEY=VALUE")
        key, value = item.split("=", 1)
        out[key] = yaml.safe_load(value)
    return out


def run(args: argparse.Namespace) -> int:
    from mrsan.env.config import make_env_config
    from mrsan.env.parallel_env import CircleCrossingEnv
    from mrsan.env.render import EpisodeTrace, save_gif

    overrides = parse_overrides(args.set)
    if args.config:
        from mrsan.experiment import load_experiment

        cfg = load_experiment(args.config, overrides).env
    else:
        cfg = make_env_config(overrides)
    policy = None
    if args.method != "random":
        from mrsan.eval.policy import strip_global
        from mrsan.eval.registry import load_policy

        policy = load_policy(args.method, args.checkpoint, cfg)
        cfg = cfg.replace(**policy.required_env())
    env = CircleCrossingEnv(cfg, render_mode="rgb_array")
    obs, _ = env.reset(seed=args.seed)
    if policy is not None:
        policy.reset(cfg)
    rng = np.random.default_rng(args.seed)
    infos = {}
    while env.agents:
        if policy is None:
            actions = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents}
        else:
            actions = policy.act(strip_global(obs))
        obs, _, _, _, infos = env.step(actions)
    outcome = next(iter(infos.values())).get("outcome", "") if infos else ""
    out = save_gif(EpisodeTrace.from_env(env, outcome), Path(args.out), fps=args.fps)
    print(f"wrote {out} ({outcome}, {env.world.episode.t[0]} steps)")
    return 0
