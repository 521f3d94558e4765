"""Per-robot local-step reward (SPEC §5, paper Eq. 10); the first matching case wins.

1. ``reward_all_reached`` to every robot on the step all robots are at their goals;
2. ``reward_goal`` to robot i on the step it reaches its goal;
3. ``reward_collision`` on a collision involving robot i;
4. a parked robot (at its goal before this step) gets nothing more;
5. max(−1/d, ``discomfort_min_penalty``) if d ≤ ``discomfort_dist`` (d = surface distance
   to the closest human);
6. otherwise ``progress_weight``·(dis_{t−1} − dis_t) to the goal (``progress_shaping:
   paper``), or ``progress_weight``·(dis_{t−1} − γ·dis_t) (``potential``: potential-based
   shaping, Ng et al. 1999, which leaves the optimal policy unchanged; the paper's form adds
   −w(1−γ)·dis_t per step, a tax on being far from the goal that detours pay).

A macro-action's reward is Σ_k γ^k r_k over its local steps (the env kernel sums it).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def robot_reward(all_reached, reached_now, collided, parked_before, human_dist,
                 goal_dist_prev, goal_dist_now,
                 reward_all_reached, reward_goal, reward_collision,
                 discomfort_dist, discomfort_min_penalty, progress_weight, progress_discount=1.0):
    if all_reached:
        return reward_all_reached
    if reached_now:
        return reward_goal
    if collided:
        return reward_collision
    if parked_before:
        return 0.0
    if human_dist <= discomfort_dist:
        if human_dist <= 0.0:
            return discomfort_min_penalty
        return max(-1.0 / human_dist, discomfort_min_penalty)
    return progress_weight * (goal_dist_prev - progress_discount * goal_dist_now)
