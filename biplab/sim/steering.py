"""Steering around the arena's other objects: the walking direction nearest the goal's that passes each of them.

Both walkers use it: the toe-out walker of the 10-DOF body (``gait_toeout.ToeOutWalker``) and the experiment's
quasi-static 12-DOF walker (``walker.Walker`` with ``WalkerConfig.clearance_m`` set). A walker is told where the
objects that are not its goal are (``walker.obstacles``, floor xy, set like ``walker.goal``): their true positions
(``true_obstacles``) or where vision last saw them (``biplab.experiment.vision_goal.VisionGoal.obstacles``).
"""

from __future__ import annotations

import math

import numpy as np

from biplab.sim.gait import wrap_angle as wrap


def clear_direction(origin, to_goal: float, distance: float, obstacles, heading: float, clearance_m: float,
                    avoid_range_m: float) -> float:
    """Return the walking direction (world yaw, rad) from ``origin`` nearest ``to_goal`` (the goal's direction,
    ``distance`` away) whose line passes each obstacle nearer than the goal (and within ``avoid_range_m``) at
    least ``clearance_m`` away: each such obstacle blocks the directions within asin(clearance / its distance)
    of its own (all within 90 deg once it is nearer than the clearance). Of the free directions (the goal's,
    else the blocked cones' edges) it takes the one nearest the goal's, counting a change from ``heading`` half
    as much, so that the walker keeps passing on the side it chose; with none free, the goal's."""
    origin = np.asarray(origin, float)[:2]
    cones = []
    for xy in obstacles:
        v = np.asarray(xy[:2], float) - origin
        d = float(np.hypot(*v))
        if d > avoid_range_m or d > distance + clearance_m:
            continue
        half = math.pi / 2 if d <= clearance_m else math.asin(clearance_m / d)
        cones.append((math.atan2(v[1], v[0]), half))
    candidates = [to_goal] + [a + s * (h + 1e-6) for a, h in cones for s in (-1.0, 1.0)]
    free = [c for c in candidates if all(abs(wrap(c - a)) >= h for a, h in cones)]
    if not free:
        return to_goal
    return min(free, key=lambda c: abs(wrap(c - to_goal)) + 0.5 * abs(wrap(c - heading)))


def true_obstacles(physics, walker=None) -> list:
    """The other objects' true floor positions (xy): what a walker steers around on ground truth."""
    target = physics.target_label()
    return [xy[:2] for label, xy in physics.object_positions().items() if label != target]
