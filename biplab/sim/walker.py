"""A walking controller: the pattern generator plus the online controllers, steered toward a goal point.

``Walker`` is the policy side of the scripted walk: each control tick it reads the robot's sensors through the
task's ``Physics`` accessors and returns the 10 joint references for ``env.step``. Between steps it decides the next
step (length and heading) from a goal position given by its caller (ground truth, or vision).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biplab.sim import body, controllers, gait

STOP_DISTANCE_M = 0.40  # aim to stop this far from the object's centre (the reach radius is 0.5 m)


@dataclasses.dataclass(frozen=True)
class WalkerConfig:
    """The walking pattern and controller settings."""

    gait: gait.GaitConfig = gait.GaitConfig()
    controllers: controllers.ControllerConfig = controllers.ControllerConfig()
    stop_distance_m: float = STOP_DISTANCE_M
    settle_s: float = 0.6  # blend from the start pose into the walking posture

    def __post_init__(self) -> None:
        if not self.stop_distance_m > 0:
            raise ValueError(f"stop_distance_m must be positive, got {self.stop_distance_m!r}")
        if not self.settle_s > 0:
            raise ValueError(f"settle_s must be positive, got {self.settle_s!r}")


class Walker:
    """Turns goal positions into steps and steps into per-tick joint references with feedback."""

    def __init__(self, config: WalkerConfig, control_dt: float) -> None:
        self.config = config
        self.dt = control_dt
        self._plan: gait.StepPlan | None = None
        self._tick = 0
        self._swing = "right"
        self._steps_taken = 0
        self._prev_length = 0.0
        self._hold_s = 0.0
        self._landing = {leg: 0.0 for leg in body.LEGS}
        self.goal: np.ndarray | None = None
        self.standing = True
        self.events: list[str] = []

    # --- lifecycle ------------------------------------------------------------------------------------------
    def reset(self, physics) -> None:
        """Start from the robot's current pose: blend into the walking posture over ``settle_s``."""
        feet = physics.foot_poses()
        left = gait.Foot(feet["left"][0][0], feet["left"][0][1], feet["left"][1])
        right = gait.Foot(feet["right"][0][0], feet["right"][0][1], feet["right"][1])
        self.pg = gait.PatternGenerator(self.config.gait, self.dt, left, right)
        home = self.pg.plan_step("right", right, stand_still=True)
        n = max(1, int(round(self.config.settle_s / self.dt)))
        start = physics.joint_angle_array()
        blend = gait._smooth(np.arange(1, n + 1) / n)[:, None]
        joints = start + (home.joints_deg[0] - start) * blend
        self._plan = dataclasses.replace(
            home, joints_deg=joints, stage=np.ones(n, dtype=int), zmp_ref=np.repeat(home.zmp_ref[:1], n, 0),
            pelvis=np.repeat(home.pelvis[:1], n, 0), sway=np.zeros(n))
        self._tick = 0
        self._swing = "right"
        self.standing = True

    # --- per tick -------------------------------------------------------------------------------------------
    def __call__(self, physics) -> np.ndarray:
        """Return the joint references (deg) for the next control tick."""
        if self._plan is None:
            raise RuntimeError("Walker.reset(physics) must be called before the first tick")
        if self._tick >= len(self._plan.stage):
            self._next_step(physics)
        plan, k = self._plan, self._tick
        ref = plan.joints_deg[k].copy()
        cfg = self.config.controllers
        stance = "left" if plan.swing_leg == "right" else "right"
        if cfg.damping:
            rate = physics.gyro()  # torso frame: x roll rate, y pitch rate (forward +)
            s = body.leg_sign(stance)
            ref[_IDX[f"{stance}_ankle_pitch"]] -= s * math.degrees(cfg.damping_gain_pitch_s * rate[1])
            ref[_IDX[f"{stance}_hip_roll"]] += math.degrees(cfg.damping_gain_roll_s * rate[0])
        self._tick += 1
        return ref

    # --- between steps --------------------------------------------------------------------------------------
    def _next_step(self, physics) -> None:
        """Plan the next step toward the goal (or stand when there is none or it is reached)."""
        cfg = self.config
        length, heading, stand = 0.0, self.pg.heading, True
        if self.goal is not None:
            pos = physics.torso_position()
            delta = self.goal[:2] - pos[:2]
            dist = float(np.hypot(*delta))
            bearing = math.atan2(delta[1], delta[0]) - self.pg.heading
            bearing = math.atan2(math.sin(bearing), math.cos(bearing))
            turn_max = math.radians(cfg.gait.max_turn_per_step_deg)
            turn = max(-turn_max, min(turn_max, bearing))
            remaining = dist - cfg.stop_distance_m
            if remaining > 0.05 or abs(bearing) > math.radians(10):
                stand = False
                heading = self.pg.heading + turn
                aligned = max(0.0, math.cos(bearing)) if abs(bearing) < math.radians(30) else 0.0
                length = min(cfg.gait.step_length_m, max(0.0, remaining), self._prev_length + 0.05) * aligned
        self.standing = stand and self._prev_length == 0.0
        if self.standing:
            self._plan = self.pg.plan_step(self._swing, self.pg.feet[self._swing], stand_still=True)
            self._prev_length = 0.0
        else:
            landing = self.pg.landing_for(self._swing, length, heading)
            self._plan = self.pg.plan_step(self._swing, landing)
            self._prev_length = length
            self._swing = "left" if self._swing == "right" else "right"
            self._steps_taken += 1
        self._tick = 0

    @property
    def steps_taken(self) -> int:
        """Steps (single-foot moves) taken so far."""
        return self._steps_taken


_IDX = {name: i for i, name in enumerate(body.JOINTS)}
