"""Scenario generation (SPEC §1): circle crossing with rejection sampling, and human goal changes.

A test case is fully determined by ``(config, seed)``: robots, then humans, are drawn from
one ``numpy.random.Generator`` seeded with the case's seed. Human goal changes during the
episode draw from a per-environment splitmix64 stream (``rng_state``) seeded from the
same generator, so numba kernels can draw without Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

MAX_TRIES = 10_000


@dataclass(frozen=True)
class CircleCrossingCase:
    robot_pos: np.ndarray   # [N, 2]
    robot_goal: np.ndarray  # [N, 2]
    human_pos: np.ndarray   # [M, 2]
    human_goal: np.ndarray  # [M, 2]
    rng_state: np.uint64    # seed of the in-episode splitmix64 stream


def sample_circle_crossing(rng: np.random.Generator, num_robots: int, num_humans: int, *,
                           circle_radius: float, noise: float, clearance: float,
                           robot_radius: float, human_radius: float) -> CircleCrossingCase:
    """Draw starts and goals on a circle: uniform angle, antipodal goal, uniform noise of
    ±``noise`` m per axis on both.

    Each new agent's start keeps ``r_i + r_j + clearance`` from every earlier start and its
    goal the same from every earlier goal (robots first, then humans, all mutually clear).
    The uniforms come from ``rng`` in chunks; the rejection loop itself runs in numba.
    """
    n = num_robots + num_humans
    radii = np.empty(n)
    radii[:num_robots] = robot_radius
    radii[num_robots:] = human_radius
    starts = np.empty((n, 2))
    goals = np.empty((n, 2))
    u = rng.random(_DRAWS * n * 4)
    while True:
        placed = _place_on_circle(u, radii, circle_radius, noise, clearance, starts, goals)
        if placed == n:
            break
        if u.size >= _DRAWS * n * MAX_TRIES:
            raise ValueError(f"could not place agent {placed} of {n} on a circle of radius "
                             f"{circle_radius} m after {MAX_TRIES} tries per agent; use fewer agents "
                             "or a larger circle")
        u = np.concatenate([u, rng.random(u.size)])  # same prefix: the case stays a function of the seed
    seed = np.uint64(rng.integers(0, 2**63 - 1, dtype=np.int64))
    return CircleCrossingCase(starts[:num_robots], goals[:num_robots], starts[num_robots:],
                              goals[num_robots:], seed)


_DRAWS = 5  # uniforms per placement try: angle + 4 noise components


@njit(cache=True)
def _place_on_circle(u, radii, circle_radius, noise, clearance, starts, goals):
    """Rejection-sample every agent from the uniforms ``u``; returns how many were placed."""
    n = radii.shape[0]
    idx = 0
    for k in range(n):
        placed = False
        while idx + _DRAWS <= u.shape[0]:
            angle = u[idx] * 2.0 * math.pi
            sx = circle_radius * math.cos(angle) + (2.0 * u[idx + 1] - 1.0) * noise
            sy = circle_radius * math.sin(angle) + (2.0 * u[idx + 2] - 1.0) * noise
            gx = -circle_radius * math.cos(angle) + (2.0 * u[idx + 3] - 1.0) * noise
            gy = -circle_radius * math.sin(angle) + (2.0 * u[idx + 4] - 1.0) * noise
            idx += _DRAWS
            ok = True
            for j in range(k):
                min_d = radii[k] + radii[j] + clearance
                if (math.hypot(sx - starts[j, 0], sy - starts[j, 1]) < min_d
                        or math.hypot(gx - goals[j, 0], gy - goals[j, 1]) < min_d):
                    ok = False
                    break
            if ok:
                starts[k, 0] = sx
                starts[k, 1] = sy
                goals[k, 0] = gx
                goals[k, 1] = gy
                placed = True
                break
        if not placed:
            return k
    return n


@njit(cache=True)
def splitmix_uniform(state, e):
    """Next uniform [0, 1) of env ``e``'s splitmix64 stream (``state`` is uint64[E])."""
    z = state[e] + np.uint64(0x9E3779B97F4A7C15)
    state[e] = z
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def new_human_goal(state, e, circle_radius, noise):
    """A fresh goal on the circle for a human who arrived (uniform angle plus noise)."""
    angle = splitmix_uniform(state, e) * 2.0 * math.pi
    nx = (2.0 * splitmix_uniform(state, e) - 1.0) * noise
    ny = (2.0 * splitmix_uniform(state, e) - 1.0) * noise
    return circle_radius * math.cos(angle) + nx, circle_radius * math.sin(angle) + ny
