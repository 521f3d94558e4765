"""In-process A/B of BatchedWorld.step: another checkout's world.py (argv[1], a checkout
root, loaded under another module name) against this one's, interleaved in 0.25 s blocks so
that machine drift hits both alike. Prints median env-steps/s per case and the new/base ratio.

Usage: python results/bench/kernel_state/ab_inprocess.py /path/to/base/checkout [rounds]"""
import importlib.util, statistics as st, sys, time
import numpy as np
from mrsan.env.config import EnvConfig
import mrsan.env.world as new_world

spec = importlib.util.spec_from_file_location("world_base", sys.argv[1] + "/mrsan/env/world.py")
base_world = importlib.util.module_from_spec(spec); sys.modules["world_base"] = base_world; spec.loader.exec_module(base_world)

def done_of(w):
    d = getattr(w, "decision", None)
    return (d.terminated | d.truncated) if d is not None else (w.terminated | w.truncated)

def steps_of(w):
    d = getattr(w, "decision", None)
    return d.steps_done if d is not None else w.steps_done

class Runner:
    def __init__(self, mod, cfg, E):
        self.w = mod.BatchedWorld(cfg, E); self.E = E
        for e in range(E): self.w.reset_env(e, e)
        self.acts = np.random.default_rng(0).uniform(-1, 1, (64, E, cfg.num_robots, self.w.action_dim))
        self.seed = E; self.k = 0
        self.w.step(self.acts[0])
    def block(self, seconds):
        n = 0; t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for _ in range(16):
                self.w.step(self.acts[self.k % 64]); self.k += 1
                n += int(steps_of(self.w).sum())
                for e in np.flatnonzero(done_of(self.w)):
                    self.w.reset_env(int(e), self.seed); self.seed += 1
        return n / (time.perf_counter() - t0)

cases = [("3r10h macro", dict(num_robots=3, num_humans=10)), ("5r10h macro", dict(num_robots=5, num_humans=10)),
         ("3r10h direct", dict(num_robots=3, num_humans=10, action_mode="direct"))]
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 12
print("| case | E | base env-steps/s | new env-steps/s | new/base (median of per-round ratios) |")
print("|---|---|---|---|---|")
for name, kw in cases:
    cfg = EnvConfig(**kw)
    for E in (1, 16):
        b, n = Runner(base_world, cfg, E), Runner(new_world, cfg, E)
        rb, rn = [], []
        for r in range(rounds):
            if r % 2: rn.append(n.block(0.25)); rb.append(b.block(0.25))
            else: rb.append(b.block(0.25)); rn.append(n.block(0.25))
        ratio = st.median([x / y for x, y in zip(rn, rb)])
        print(f"| {name} | {E} | {st.median(rb):,.0f} | {st.median(rn):,.0f} | {ratio:.3f} |", flush=True)
