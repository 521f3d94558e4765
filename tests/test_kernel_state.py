"""The world's named kernel containers: what the kernels receive is exactly the world's arrays, in field order."""

import inspect

import numpy as np

from mrsan.env.config import EnvConfig
from mrsan.env.world import (BatchedWorld, Belief, CrowdScratch, Decision, Episode, Humans, KernelState,
                             Observations, Robots, Trace, _reset_state, _step_kernel)

OBS_KEY = {"self_": "self", "global_": "global"}  # Observations field -> world.obs key
CONTAINERS = dict(robots=Robots, humans=Humans, decision=Decision, episode=Episode,
                  crowd_scratch=CrowdScratch, trace=Trace, belief=Belief)
ATTRIBUTE = dict(crowd_scratch="scratch")  # KernelState field -> world attribute


def test_the_kernel_gets_the_worlds_own_arrays_in_field_order():
    w = BatchedWorld(EnvConfig(num_robots=3), 2, record=True)
    assert KernelState._fields == ("robots", "humans", "observations", "decision", "episode",
                                   "crowd_scratch", "trace", "belief")
    for name, plain in w._kernel_args._asdict().items():
        assert type(plain) is tuple, name
        if name == "observations":
            expected = [w.obs[OBS_KEY.get(f, f)] for f in Observations._fields]
        else:
            box = getattr(w, ATTRIBUTE.get(name, name))
            assert isinstance(box, CONTAINERS[name]), name
            expected = list(box)
        assert len(plain) == len(expected) and all(a is b for a, b in zip(plain, expected)), name
    assert set(w.obs) == {OBS_KEY.get(f, f) for f in Observations._fields}
    assert type(w._kernel_state) is tuple
    assert all(a is b for a, b in zip(w._kernel_state, w._kernel_args))


def test_kernel_parameters_are_named_like_the_containers():
    step = list(inspect.signature(_step_kernel.py_func).parameters)
    assert step == ["P", "actions", "live", "state", "record"]
    reset = list(inspect.signature(_reset_state.py_func).parameters)
    assert reset[5:] == ["robots", "humans", "decision", "episode"]


def test_container_dtypes_and_shapes():
    w = BatchedWorld(EnvConfig(num_robots=3, num_humans=4), 2)
    assert w.robots.reached.dtype == np.bool_ and w.robots.pos.shape == (2, 3, 2)
    assert w.humans.rng_state.dtype == np.uint64 and w.humans.orca_radius.shape == (4,)
    assert w.episode.collision.dtype == np.int8 and w.episode.t.dtype == np.int64
    assert w.decision.steps_done.shape == (2,) and w.trace.robots.shape[1] == 1  # no record
    assert all(a.dtype == np.float32 for a in w.obs.values())
    assert w.belief.humans.shape == (2, 3, 4, 7) and w.belief.robots.shape == (2, 3, 2, 7)
    assert w.belief.humans.dtype == np.float64
