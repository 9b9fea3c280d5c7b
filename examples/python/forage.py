"""Forage without communication, as a pure controller: one perception slice
in, one motor command out.

The behaviour is the paper's (model.md sections 3 and 4), written anew in
Python over the same parameter set as the built-in Rust controller
(robot-agent/src/controller.rs): wander with high-gain noise; on perceiving
an attractor, acquire the nearest one (the arena attaches the robot when it
is within reach and says so in the next slice's `attached`); deliver it
home; all the while avoid obstacles (or sonar returns) and other robots.
The schemas are summed, the sum capped at length 1, times the maximum
velocity.

Like the Rust controller it reads no clock and no environment; its one
source of randomness is its own generator, seeded from the run's seed, the
scenario index, the robot and the incarnation. It is not the Rust
controller's twin: its noise stream differs, so a fleet with it runs
another (equally valid) run than `fleet sim` of the same seed.

This module imports only the standard library and reads the slice through
attribute access, so a test can feed it any object with the same fields.
"""

import math
import random

from wire import ACQUIRE, DELIVER, NONE, WANDER

# How far outside a surface a body the arena stopped there counts as
# touching it (core/src/num.rs CONTACT): twice the arena's guard of 1e-4 ft.
CONTACT = 2e-4
# Passes of the transition rules per tick, so that a chain of changes
# (deliver -> wander -> acquire) settles within one step.
MAX_TRANSITIONS = 4


class Gains:
    """The values the controller uses, read once from the run's setup
    (the JSON `fleet run` writes: config, params, profiles)."""

    def __init__(self, setup, robot):
        s = setup["params"]["schema"]
        profile = setup["profiles"][robot]

        def v(name):
            return s[name]["value"]

        self.max_velocity = profile["max_velocity"]
        self.clearance = profile["clearance"]
        self.sonar = profile["perception"] == "sonar24"
        self.obstacle_gain = v("obstacle_gain")
        self.obstacle_sphere = v("obstacle_sphere")
        self.sphere_from_surface = v("obstacle_sphere_from") == "surface"
        self.obstacle_margin = v("obstacle_min_margin")
        self.inside = v("inside_magnitude")
        self.robot_sphere = v("robot_sphere")
        self.robot_gain = {WANDER: v("robot_gain_wander"), ACQUIRE: v("robot_gain_acquire"),
                           DELIVER: v("robot_gain_deliver")}
        self.goal = v("goal_gain")
        self.noise = {WANDER: (v("noise_gain_wander"), v("noise_persistence_wander")),
                      ACQUIRE: (v("noise_gain_busy"), v("noise_persistence_busy")),
                      DELIVER: (v("noise_gain_busy"), v("noise_persistence_busy"))}


def effective_sphere(radius, sphere, margin, from_surface):
    """The sphere of influence used for an obstacle of (grown) radius
    `radius`: never less than `radius + margin`."""
    if from_surface:
        return radius + max(sphere, margin)
    return max(sphere, radius + margin)


def avoid(px, py, cx, cy, radius, sphere, gain, inside, contact):
    """avoid-static-obstacle: zero beyond the sphere, a linear ramp from the
    surface to the sphere, `inside` at or within the surface; away from the
    centre."""
    ax, ay = px - cx, py - cy
    d2 = ax * ax + ay * ay
    if d2 > sphere * sphere:
        return 0.0, 0.0
    d = math.sqrt(d2)
    magnitude = gain * (sphere - d) / (sphere - radius) if d > radius + contact else inside
    if d == 0.0:
        return 0.0, 0.0
    return ax * magnitude / d, ay * magnitude / d


def toward(px, py, gx, gy, gain):
    """move-to-goal: `gain` along the unit vector to the goal; zero at it."""
    dx, dy = gx - px, gy - py
    d = math.hypot(dx, dy)
    if d == 0.0:
        return 0.0, 0.0
    return gain * dx / d, gain * dy / d


class Noise:
    """A random unit direction held for `persistence` steps, times a gain."""

    def __init__(self, rng):
        self.rng = rng
        self.direction = (0.0, 0.0)
        self.left = 0

    def sample(self, gain, persistence):
        if self.left == 0:
            angle = 2.0 * math.pi * self.rng.random()
            self.direction = (math.cos(angle), math.sin(angle))
            self.left = max(1, persistence)
        self.left -= 1
        return gain * self.direction[0], gain * self.direction[1]


def nearest_attractor(p):
    """The id of the nearest perceived attractor (ties by id), or None."""
    px, py = p.position[0], p.position[1]
    best = None
    for k in range(p.n_attractors):
        a = p.attractors[k]
        d2 = (a.position[0] - px) ** 2 + (a.position[1] - py) ** 2
        if best is None or (d2, a.id) < best:
            best = (d2, a.id)
    return None if best is None else best[1]


def attractor_position(p, ident):
    for k in range(p.n_attractors):
        a = p.attractors[k]
        if a.id == ident:
            return a.position[0], a.position[1]
    return None


class Forage:
    """One robot's Forage controller at communication level none."""

    def __init__(self, setup, robot, incarnation):
        c = setup["config"]
        self.robot = robot
        self.gains = Gains(setup, robot)
        # A restarted agent (incarnation 1, 2, ...) draws a fresh stream.
        seed = f"fleet-forage:{c['seed']}:{c['run']}:{robot}:{incarnation}"
        self.noise = Noise(random.Random(seed))
        self.state = WANDER
        self.target = NONE

    def tick(self, p):
        """This step's command for slice `p`: (velocity x, velocity y,
        state, target attractor or NONE)."""
        for _ in range(MAX_TRANSITIONS):
            state, target = self.next_state(p)
            if (state, target) == (self.state, self.target):
                break
            self.state, self.target = state, target
        vx, vy = self.velocity(p)
        return vx, vy, self.state, self.target

    def next_state(self, p):
        if p.attached != NONE:
            return DELIVER, NONE
        if self.state == DELIVER:
            return WANDER, NONE
        if self.state == ACQUIRE and attractor_position(p, self.target) is not None:
            return ACQUIRE, self.target
        k = nearest_attractor(p)
        return (WANDER, NONE) if k is None else (ACQUIRE, k)

    def velocity(self, p):
        g = self.gains
        px, py = p.position[0], p.position[1]
        gain, persistence = g.noise[self.state]
        sx, sy = self.noise.sample(gain, persistence)
        goal = None
        if self.state == ACQUIRE:
            goal = attractor_position(p, self.target)
        elif self.state == DELIVER:
            goal = (p.home[0], p.home[1])
        if goal is not None:
            dx, dy = toward(px, py, goal[0], goal[1], g.goal)
            sx, sy = sx + dx, sy + dy
        ox, oy = self.obstacle_repulsion(p, px, py)
        sx, sy = sx + ox, sy + oy
        robot_gain = g.robot_gain[self.state]
        for k in range(p.n_robots):
            r = p.robots[k]
            dx, dy = avoid(px, py, r.position[0], r.position[1], 0.0, g.robot_sphere, robot_gain, g.inside, 0.0)
            sx, sy = sx + dx, sy + dy
        length = math.hypot(sx, sy)
        if length > 1.0:
            sx, sy = sx / length, sy / length
        return sx * g.max_velocity, sy * g.max_velocity

    def obstacle_repulsion(self, p, px, py):
        g = self.gains
        sx = sy = 0.0
        if g.sonar:
            # Each return is a point obstacle: a robot or an obstacle's surface.
            radius = g.clearance
            sphere = effective_sphere(radius, g.obstacle_sphere, g.obstacle_margin, g.sphere_from_surface)
            n = p.n_sonar
            for k in range(n):
                rng = p.sonar[k]
                if rng < p.sonar_max_range:
                    angle = 2.0 * math.pi * k / n
                    cx, cy = px + math.cos(angle) * rng, py + math.sin(angle) * rng
                    dx, dy = avoid(px, py, cx, cy, radius, sphere, g.obstacle_gain, g.inside, CONTACT)
                    sx, sy = sx + dx, sy + dy
        else:
            for k in range(p.n_obstacles):
                o = p.obstacles[k]
                radius = o.radius + g.clearance
                sphere = effective_sphere(radius, g.obstacle_sphere, g.obstacle_margin, g.sphere_from_surface)
                dx, dy = avoid(px, py, o.centre[0], o.centre[1], radius, sphere, g.obstacle_gain, g.inside, CONTACT)
                sx, sy = sx + dx, sy + dy
        return sx, sy
