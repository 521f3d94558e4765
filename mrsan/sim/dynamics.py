"""Robot dynamics (SPEC §2, paper Eq. 1–3) and the velocity-tracking controller built on them.

One robot step takes an acceleration vector and a commanded heading. The acceleration is
scaled down to ``max_accel`` (never clipped per axis); the heading change is limited by
``max_turn`` and, while moving, by the minimum turning radius (|Δθ| ≤ ‖v‖Δt / R_min);
a nearly stopped robot (‖v‖ < ``rotate_in_place_speed``) may rotate in place up to
``max_turn``. The speed is rotated onto the new heading first, then accelerated and capped
at ``v_pref``; the position moves by the trapezoid of the rotated and the new velocity.

``track_velocity`` turns a desired velocity into the action that gets closest to it
within those limits: macro-actions and every baseline drive the robot through it, so no
method gets infinite acceleration.

All functions here are scalar numba kernels, callable from other kernels.
"""

from __future__ import annotations

import math

from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def wrap_angle(a):
    """Angle wrapped to [-π, π)."""
    return (a + math.pi) % TWO_PI - math.pi


@njit(cache=True)
def heading_limit(speed, max_turn, min_turn_radius, time_step, rotate_in_place_speed):
    """Largest |Δθ| allowed this step at the current speed (the tighter of both limits)."""
    if speed < rotate_in_place_speed or min_turn_radius <= 0.0:
        return max_turn
    return min(max_turn, speed * time_step / min_turn_radius)


@njit(cache=True)
def limited_heading(theta, theta_cmd, speed, max_turn, min_turn_radius, time_step, rotate_in_place_speed):
    """The heading actually reached when ``theta_cmd`` is commanded from ``theta``."""
    lim = heading_limit(speed, max_turn, min_turn_radius, time_step, rotate_in_place_speed)
    d = wrap_angle(theta_cmd - theta)
    if d > lim:
        d = lim
    elif d < -lim:
        d = -lim
    return wrap_angle(theta + d)


@njit(cache=True)
def robot_step(px, py, vx, vy, theta, ax, ay, theta_cmd, v_pref,
               max_accel, max_turn, min_turn_radius, time_step, rotate_in_place_speed):
    """One step of SPEC §2 dynamics -> (px, py, vx, vy, theta)."""
    a_norm = math.hypot(ax, ay)
    if a_norm > max_accel:
        s = max_accel / a_norm
        ax *= s
        ay *= s
    speed = math.hypot(vx, vy)
    th = limited_heading(theta, theta_cmd, speed, max_turn, min_turn_radius, time_step,
                         rotate_in_place_speed)
    vrx = speed * math.cos(th)
    vry = speed * math.sin(th)
    nvx = vrx + ax * time_step
    nvy = vry + ay * time_step
    n_speed = math.hypot(nvx, nvy)
    if n_speed > v_pref:
        s = v_pref / n_speed
        nvx *= s
        nvy *= s
    npx = px + 0.5 * (vrx + nvx) * time_step
    npy = py + 0.5 * (vry + nvy) * time_step
    return npx, npy, nvx, nvy, th


@njit(cache=True)
def _accel_to(dvx, dvy, speed, th, max_accel, time_step):
    """Acceleration taking the speed, rotated onto heading ``th``, to (dvx, dvy) in one step,
    scaled down (never clipped per axis) to ``max_accel``."""
    ax = (dvx - speed * math.cos(th)) / time_step
    ay = (dvy - speed * math.sin(th)) / time_step
    a_norm = math.hypot(ax, ay)
    if a_norm > max_accel:
        s = max_accel / a_norm
        ax *= s
        ay *= s
    return ax, ay


@njit(cache=True)
def track_velocity(vx, vy, theta, dvx, dvy,
                   max_accel, max_turn, min_turn_radius, time_step, rotate_in_place_speed):
    """Action (ax, ay, theta_cmd) that brings the velocity closest to (dvx, dvy) in one step."""
    d_speed = math.hypot(dvx, dvy)
    theta_cmd = math.atan2(dvy, dvx) if d_speed > 1e-9 else theta
    speed = math.hypot(vx, vy)
    th = limited_heading(theta, theta_cmd, speed, max_turn, min_turn_radius, time_step,
                         rotate_in_place_speed)
    ax, ay = _accel_to(dvx, dvy, speed, th, max_accel, time_step)
    return ax, ay, theta_cmd


@njit(cache=True)
def brake_and_turn(vx, vy, theta, heading_cmd,
                   max_accel, max_turn, min_turn_radius, time_step, rotate_in_place_speed):
    """Action (ax, ay, theta_cmd) that stops the robot as fast as the limits allow while
    turning toward ``heading_cmd`` (in place once it is nearly stopped)."""
    speed = math.hypot(vx, vy)
    th = limited_heading(theta, heading_cmd, speed, max_turn, min_turn_radius, time_step,
                         rotate_in_place_speed)
    ax, ay = _accel_to(0.0, 0.0, speed, th, max_accel, time_step)
    return ax, ay, heading_cmd


@njit(cache=True)
def waypoint_velocity(px, py, wx, wy, v_pref, time_step):
    """Desired velocity of the macro-action's local controller: head for the waypoint,
    at most v_pref, slow enough to stop on it."""
    dx = wx - px
    dy = wy - py
    dist = math.hypot(dx, dy)
    if dist < 1e-9:
        return 0.0, 0.0
    speed = min(v_pref, dist / time_step)
    return dx / dist * speed, dy / dist * speed
