"""Where one PPO iteration's time goes, and how far training runs from the CPU's multiply-add limit.

``mrsan bench profile`` (issue 29) builds the model and vec env exactly as ``mrsan train``
does for one experiment (by default the Table I SAMARL configuration), runs a few rollouts
and updates, and reports:

* **the time split** of an iteration (one rollout + one update), from wall-clock timers
  around each part: environment stepping (the vec backend's ``step_wait`` below
  VecNormalize, of which the PettingZoo env's own ``step``), the actor's and the critic's
  extractors in the rollout and in the update, the update's optimizer steps, the rest of the
  policy (heads, distribution) and what is left (SB3's buffer and bookkeeping, the loss,
  backward passes: named per bucket below);
* **the multiply-adds** per env step of the model: actor and critic, rollout (forward) and
  update (forward and backward, ``n_epochs`` passes), counted by torch's
  ``FlopCounterMode`` (FLOPs / 2);
* **the CPU's multiply-add rate** on this thread count for the matrix products the model
  actually runs (every ``mm``/``addmm``/``bmm`` shape recorded in one forward, each timed
  alone), and for one large square product (the machine's practical peak).

The ratio of the model's multiply-adds per second of training to those rates says how far
training runs from what the CPU can do. Timers add a little overhead; the split is of the
profiled run, the env-steps/s beside it is ``mrsan bench train``'s.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

import yaml

from mrsan.run_info import write_json

#: the experiment profiled by default: Table I's SAMARL at 90° 10&3
DEFAULT_CONFIG = "configs/samarl_fov90_h10_r3.yaml"
#: matrix-product ops whose shapes are recorded and timed
MATMUL_OPS = ("mm", "addmm", "bmm")


class Timers:
    """Wall-clock seconds per bucket, accumulated by :meth:`wrap`ped callables."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: Counter = Counter()

    def wrap(self, fn, bucket):
        """``fn`` timed into ``bucket`` (a name, or a callable returning one at call time)."""
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                name = bucket() if callable(bucket) else bucket
                self.seconds[name] += time.perf_counter() - start
                self.calls[name] += 1
        return timed


def _experiment_for_profile(config: str, tmp: Path, threads: int, backend: str):
    from mrsan.experiment import load_experiment

    data = yaml.safe_load(Path(config).read_text())
    data["train"] = dict(data.get("train") or {}) | {"eval_episodes": 0, "progress_bar": False,
                                                      "vec_backend": backend, "torch_threads": threads}
    path = tmp / Path(config).name
    path.write_text(yaml.safe_dump(data))
    return load_experiment(path)


def _instrument(model, venv, timers: Timers) -> None:
    """Wrap the parts of one iteration in timers (instance attributes only; nothing global
    except the env class's ``step``, restored by the caller)."""
    policy = model.policy
    inside_values = [False]  # in SB3's predict_values (the rollout's bootstrap values), not in forward

    def bucket(module, name: str) -> str:
        phase = "update" if module.training else "rollout"  # SB3 sets the mode per phase
        return f"{phase}: {name} extractor" + (" (bootstrap values)" if inside_values[0] else "")

    for name, extractor in (("actor", policy.pi_features_extractor), ("critic", policy.vf_features_extractor)):
        extractor.forward = timers.wrap(extractor.forward, lambda m=extractor, n=name: bucket(m, n))
    policy.forward = timers.wrap(policy.forward, "rollout: policy forward (total)")
    predict_values = policy.predict_values

    def flagged_predict_values(*args, **kwargs):
        inside_values[0] = True
        try:
            return predict_values(*args, **kwargs)
        finally:
            inside_values[0] = False

    policy.predict_values = timers.wrap(flagged_predict_values, "rollout: bootstrap values (total)")
    policy.evaluate_actions = timers.wrap(policy.evaluate_actions, "update: forward (total)")
    policy.optimizer.step = timers.wrap(policy.optimizer.step, "update: optimizer steps")
    inner = venv.venv  # below VecNormalize: the vec backend (SuperSuit or native)
    if hasattr(inner, "world"):  # the native backend steps every copy in one BatchedWorld
        inner.world.step = timers.wrap(inner.world.step, "env step")
    inner.step_wait = timers.wrap(inner.step_wait, "rollout: vec env step (total)")
    model.collect_rollouts = timers.wrap(model.collect_rollouts, "rollout (total)")
    model.train = timers.wrap(model.train, "update (total)")


def _split(timers: Timers, iterations: int) -> list[dict]:
    """Exclusive buckets (seconds per iteration) from the nested timers."""
    s = {k: v / iterations for k, v in timers.seconds.items()}
    g = lambda k: s.get(k, 0.0)  # noqa: E731
    rows = [
        ("environment step (PettingZoo env)", g("env step")),
        ("vec backend around the env (SuperSuit/native adapter)", g("rollout: vec env step (total)") - g("env step")),
        ("rollout: actor extractor", g("rollout: actor extractor")),
        ("rollout: critic extractor", g("rollout: critic extractor")),
        ("rollout: heads and sampling", g("rollout: policy forward (total)") - g("rollout: actor extractor")
         - g("rollout: critic extractor")),
        ("rollout: bootstrap values (SB3's predict_values: truncated episodes, the rollout's end)",
         g("rollout: bootstrap values (total)")),
        ("rollout: SB3 (VecNormalize, buffer, callbacks)", g("rollout (total)") - g("rollout: vec env step (total)")
         - g("rollout: policy forward (total)") - g("rollout: bootstrap values (total)")),
        ("update: actor extractor forward", g("update: actor extractor")),
        ("update: critic extractor forward", g("update: critic extractor")),
        ("update: heads and log-probabilities", g("update: forward (total)") - g("update: actor extractor")
         - g("update: critic extractor")),
        ("update: optimizer steps", g("update: optimizer steps")),
        ("update: backward, loss and batching", g("update (total)") - g("update: forward (total)")
         - g("update: optimizer steps")),
    ]
    total = g("rollout (total)") + g("update (total)")
    return [{"part": name, "s_per_iteration": round(sec, 5), "share": round(sec / total, 4) if total else 0.0}
            for name, sec in rows]


def count_multiply_adds(model, obs) -> dict:
    """Multiply-adds per sample of the actor and the critic, forward and forward+backward."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    policy = model.policy
    obs_t, _ = policy.obs_to_tensor(obs)
    batch = next(iter(obs_t.values())).shape[0]

    def flops(fn) -> int:
        with FlopCounterMode(display=False) as counter:
            fn()
        return counter.get_total_flops()

    def actor_out():
        return policy.action_net(policy.mlp_extractor.forward_actor(policy.pi_features_extractor(obs_t)))

    # a critic that reads the actor's view features (detached) adds no work of its own for them:
    # they are computed once, outside the count, and the actor's count has them
    with torch.no_grad():
        actor_features = policy.pi_features_extractor(obs_t) if policy.critic_reads_actor_features else None

    def critic_out():
        vf = policy.critic_input(policy.vf_features_extractor(obs_t), actor_features)
        return policy.value_net(policy.mlp_extractor.forward_critic(vf))

    was = policy.training
    policy.set_training_mode(True)
    out = {}
    for name, fn in (("actor", actor_out), ("critic", critic_out)):
        with torch.no_grad():
            forward = flops(fn)
        both = flops(lambda: fn().sum().backward())
        policy.zero_grad(set_to_none=True)
        out[name] = {"forward": forward / 2 / batch, "forward_backward": both / 2 / batch}
    policy.set_training_mode(was)
    return out


def matmul_shapes(model, obs) -> Counter:
    """Every matrix product's shape (op, operand shapes) in one actor + critic forward."""
    import torch
    from torch.utils._python_dispatch import TorchDispatchMode

    shapes: Counter = Counter()

    class Recorder(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            name = func.overloadpacket.__name__
            if name in MATMUL_OPS:
                tensors = [a for a in args if isinstance(a, torch.Tensor)]
                shapes[(name, tuple(tuple(t.shape) for t in tensors))] += 1
            return func(*args, **(kwargs or {}))

    policy = model.policy
    obs_t, _ = policy.obs_to_tensor(obs)
    with torch.no_grad(), Recorder():
        policy.forward(obs_t)
    return shapes


def _macs_of(op: str, shapes: tuple) -> int:
    if op == "mm":
        (m, k), (_, n) = shapes
        return m * k * n
    if op == "addmm":
        (m, k), (_, n) = shapes[1], shapes[2]
        return m * k * n
    (b, m, k), (_, _, n) = shapes
    return b * m * k * n


def time_matmul(op: str, shapes: tuple, seconds: float = 0.3) -> float:
    """Multiply-adds per second of one product of these shapes, repeated (float32)."""
    import torch

    args = [torch.randn(s) for s in shapes]
    fn = {"mm": torch.mm, "addmm": torch.addmm, "bmm": torch.bmm}[op]
    for _ in range(3):
        fn(*args)
    reps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        fn(*args)
        reps += 1
    return _macs_of(op, shapes) * reps / (time.perf_counter() - start)


def cpu_rates(shapes: Counter, seconds: float = 0.3) -> dict:
    """The multiply-add rate of the model's own products (each timed alone, averaged by their
    share of the model's multiply-adds) and of a 1024³ product (the practical peak)."""
    per_shape, total_macs, total_s = [], 0, 0.0
    for (op, shp), count in shapes.most_common():
        macs = _macs_of(op, shp) * count
        rate = time_matmul(op, shp, seconds / 3)
        per_shape.append({"op": op, "shapes": [list(s) for s in shp], "calls": count, "macs": macs,
                          "macs_per_s": rate})
        total_macs += macs
        total_s += macs / rate
    peak = time_matmul("mm", ((1024, 1024), (1024, 1024)), seconds)
    return {"model_shapes_macs_per_s": total_macs / total_s if total_s else None, "peak_macs_per_s": peak,
            "per_shape": per_shape}


def profile(config: str, iterations: int, threads: int, backend: str, timing_s: float = 0.3) -> dict:
    """The profile of ``iterations`` rollouts + updates of ``config`` (``timing_s``: seconds per timed product)."""
    import torch

    from mrsan.env.parallel_env import CircleCrossingEnv
    from mrsan.marl.train import _build_model
    from mrsan.marl.train_config import learned_method
    from mrsan.marl.vec_factory import make_vec_env

    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        exp = _experiment_for_profile(config, Path(tmp), threads, backend)
    method = learned_method(exp)
    pc, tc = method.ppo, method.train
    venv, model = _build_model(exp, method, make_vec_env(exp.env, tc.num_copies, 1, backend))
    rollout = pc.n_steps * venv.num_envs
    model.learn(rollout)  # warm-up: first rollout and update (allocations, numba's first calls)
    timers = Timers()
    _instrument(model, venv, timers)
    original_step = CircleCrossingEnv.step  # the SuperSuit backend steps one ParallelEnv per copy
    CircleCrossingEnv.step = timers.wrap(original_step, "env step")
    try:
        start = time.perf_counter()
        model.learn(iterations * rollout, reset_num_timesteps=False)
        wall = time.perf_counter() - start
    finally:
        CircleCrossingEnv.step = original_step
    env_steps = iterations * pc.n_steps * tc.num_copies * exp.env.steps_per_decision
    split, calls = _split(timers, iterations), dict(timers.calls)  # before the counting below calls the model
    obs = venv.reset()
    macs = count_multiply_adds(model, obs)
    shapes = matmul_shapes(model, obs)
    venv.close()

    n = exp.env.num_robots
    decisions_per_env_step = 1.0 / exp.env.steps_per_decision
    fwd = macs["actor"]["forward"] + macs["critic"]["forward"]
    fwd_bwd = macs["actor"]["forward_backward"] + macs["critic"]["forward_backward"]
    per_env_step = {"rollout": n * decisions_per_env_step * fwd,
                    "update": n * decisions_per_env_step * pc.n_epochs * fwd_bwd}
    per_env_step["total"] = per_env_step["rollout"] + per_env_step["update"]
    rates = cpu_rates(shapes, timing_s)
    env_steps_per_s = env_steps / wall
    achieved = per_env_step["total"] * env_steps_per_s
    return {"config": config, "machine": {"python": platform.python_version(), "cpu_count": os.cpu_count(),
                                          "processor": platform.processor() or platform.machine()},
            "torch_threads": threads, "backend": backend, "iterations": iterations, "env_steps": env_steps,
            "wall_s": round(wall, 2), "env_steps_per_s_profiled": round(env_steps_per_s, 1),
            "split": split, "timer_calls": calls,
            "multiply_adds_per_sample": macs, "multiply_adds_per_env_step": per_env_step,
            "achieved_macs_per_s": achieved, "cpu": {k: v for k, v in rates.items() if k != "per_shape"},
            "share_of_model_shape_rate": achieved / rates["model_shapes_macs_per_s"],
            "share_of_peak": achieved / rates["peak_macs_per_s"], "matmuls": rates["per_shape"][:12]}


def profile_table(r: dict) -> str:
    lines = [f"profile of {r['config']} ({r['backend']} backend, {r['torch_threads']} torch thread(s)): "
             f"{r['iterations']} iterations, {r['env_steps']} env steps in {r['wall_s']} s "
             f"({r['env_steps_per_s_profiled']} env-steps/s with timers)", "",
             "| part of an iteration | s per iteration | share |", "|---|---:|---:|"]
    lines += [f"| {row['part']} | {row['s_per_iteration']:.4f} | {100 * row['share']:.1f} % |" for row in r["split"]]
    m, e = r["multiply_adds_per_sample"], r["multiply_adds_per_env_step"]
    lines += ["", "| multiply-adds per robot decision | forward | forward + backward |", "|---|---:|---:|"]
    lines += [f"| {k} | {v['forward'] / 1e6:.2f} M | {v['forward_backward'] / 1e6:.2f} M |" for k, v in m.items()]
    lines += ["", f"per env step: rollout {e['rollout'] / 1e6:.2f} M, update {e['update'] / 1e6:.2f} M, "
                  f"total {e['total'] / 1e6:.2f} M multiply-adds",
              f"achieved: {r['achieved_macs_per_s'] / 1e9:.3f} G multiply-adds/s; this CPU on the model's own "
              f"matrix shapes {r['cpu']['model_shapes_macs_per_s'] / 1e9:.2f} G/s "
              f"({100 * r['share_of_model_shape_rate']:.1f} % of it), on 1024³ {r['cpu']['peak_macs_per_s'] / 1e9:.2f} G/s "
              f"({100 * r['share_of_peak']:.1f} %)"]
    return "\n".join(lines)


def run_profile_bench(args: argparse.Namespace) -> int:
    from mrsan.run_info import repository_root

    config = getattr(args, "config", None) or str(repository_root() / DEFAULT_CONFIG)
    if not Path(config).is_file():
        raise SystemExit(f"--config {config}: no such file; give an experiment YAML (default {DEFAULT_CONFIG})")
    iterations = int(getattr(args, "iterations", None) or 6)
    backend = (getattr(args, "backends", None) or "native").split(",")[0]
    result = profile(config, iterations, int(getattr(args, "threads", None) or 1), backend)
    if os.path.isabs(result["config"]):
        try:
            result["config"] = str(Path(result["config"]).resolve().relative_to(repository_root()))
        except ValueError:
            pass
    status = sys.stderr if getattr(args, "json", False) else sys.stdout
    if getattr(args, "json", False):
        import json
        print(json.dumps(result, indent=2))
    else:
        print(profile_table(result))
    if getattr(args, "out", None):
        print(f"wrote {write_json(args.out, result)}", file=status)
    return 0
