"""``torch.compile`` for the training-time passes of a MAPPO policy's features extractors.

On a CPU the extractors' cost is the overhead of many small tensor ops; Inductor fuses them
(measured on this 2-core machine, ST-transformer, one thread: forward + backward of a
192-sample mini-batch 70 -> 37 ms, a 48-robot rollout forward 18 -> 4 ms). Only the two
training call sites use the compiled modules: the rollout's ``policy.forward`` and the
update's ``evaluate_actions`` (both through ``MAPPOPolicy.extract_features``), whose batch
sizes are fixed for a run (the vec env's width and the mini-batch), so every graph is
compiled for static shapes once. Only extractors whose class sets ``compile_pays = True``
are compiled: the ST-transformer, where the minutes of compiling buy the most (the MLPs and
the SRNN stay eager; an early trial that compiled them too sped them up by less, within this
machine's run-to-run noise). Validation, evaluation and export run the plain modules
(their batch sizes vary). The compiled module shares the extractor's parameters, is never
saved, and changes no result beyond float rounding.

Compiling costs time once per process and shape: about 20-40 s with a warm Inductor cache
(``/tmp/torchinductor_<user>``), and 3-10 min cold (a new configuration, a fresh machine).
So it is opt-in (``train.compile: true``) and pays on long runs only (a 5e5-step run of
90° 10&3 trains ~45 min eager). Where compiling is impossible (no C++ compiler, an
unsupported op), the first failure is reported in one line and training goes on with the
plain modules.
"""

from __future__ import annotations

import sys
from typing import Callable

import torch
from torch import nn


def compile_pays(extractor: nn.Module) -> bool:
    """Whether an extractor is worth compiling: its class, or the class of a module inside it,
    says so with ``compile_pays = True`` (measured with ``mrsan bench train``; docs/benchmarks.md).
    The inner case is the centralized critic that reads the robot's own view through an
    ST-transformer of its own (``critic_kwargs: {local_extractor: st_transformer}``, Table I's
    SAMARL): it is compiled whole."""
    return any(bool(getattr(type(m), "compile_pays", False)) for m in extractor.modules())


def compile_extractors(policy, threads: int = 1) -> list[str]:
    """Give ``policy`` (a ``MAPPOPolicy``) compiled twins of those of its actor and critic
    extractors that gain from it; returns their class names."""
    import torch._dynamo
    import torch._inductor.config

    chosen = [m for m in (policy.pi_features_extractor, policy.vf_features_extractor) if compile_pays(m)]
    if chosen:
        torch._inductor.config.compile_threads = max(1, int(threads))  # no compile pool on a shared core
        torch._dynamo.config.automatic_dynamic_shapes = False  # one static graph per batch size
        policy.set_training_extractors({id(m): _FallbackOnFailure(m, torch.compile(m, dynamic=False))
                                        for m in chosen})
    return [type(m).__name__ for m in chosen]


class _FallbackOnFailure:
    """Call the compiled module; if compiling fails, say so once and use the plain module.

    An error the plain module raises too is a real error and propagates unchanged.
    """

    def __init__(self, plain: nn.Module, compiled: Callable):
        self.plain, self.compiled, self.failed = plain, compiled, False

    def __call__(self, obs):
        if self.failed:
            return self.plain(obs)
        try:
            return self.compiled(obs)
        except Exception as err:  # noqa: BLE001 - decided below by running the plain module
            out = self.plain(obs)
            self.failed = True
            first = (str(err).strip().splitlines() or [type(err).__name__])[0]
            print(f"torch.compile failed for {type(self.plain).__name__} ({type(err).__name__}: {first[:200]}); "
                  "training goes on without it (train.compile: false silences this)", file=sys.stderr, flush=True)
            return out
