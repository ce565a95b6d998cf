"""A walking controller: the pattern generator plus the online controllers, steered toward a goal point.

``Walker`` is the policy side of the scripted walk: each control tick it returns the joint references for
``env.step`` from the robot's sensors (through the task's ``Physics``). Whenever a step ends it plans the next one
toward ``walker.goal`` (ground truth or vision, set by its caller): turn in place while the goal is far off the
heading, walk with turning through hip yaw, shorten the last steps, close the feet and stand once the goal is
``stop_distance_m`` away.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biplab.sim import controllers, gait, stance, steering

# The walking body: on flat soles the 10-DOF body's hips stay over its feet and its pelvis level in double support
# (no ankle roll, hip roll abducts only), so single support starts with the ZMP off the sole (README, "Two bodies";
# python -m biplab.sim.study); the walker defaults to the 12-DOF variant, "10dof" stays selectable beside it.
DEFAULT_VARIANT = "12dof"
STOP_DISTANCE_M = 0.40  # aim to stop this far from the object's centre (the reach radius is 0.5 m)


@dataclasses.dataclass(frozen=True)
class WalkerConfig:
    """The walking pattern, the controller settings and the navigation rule."""

    gait: gait.GaitConfig = gait.GaitConfig()
    controllers: controllers.ControllerConfig = controllers.ControllerConfig()
    stop_distance_m: float = STOP_DISTANCE_M
    settle_s: float = 0.8  # blend from the start pose into the walking posture
    stand_s: float = 1.0  # length of one standing plan
    turn_in_place_deg: float = 30.0  # goals further off the heading than this are faced before walking
    horizon_steps: int = 3  # steps of ZMP preview
    com_from_sensors: bool = True  # start each plan from the measured CoM (else from the last plan's end)
    # quasi-static steps (gait.support = "static"): servo sag compensation, the stance ankle's CoM balance
    sag_compensation: bool = True
    foot_force: bool = True
    stance_balance: bool = True
    # Steering around the other objects (``steering.clear_direction``): None walks straight at the goal; a distance
    # (m) keeps each object in ``Walker.obstacles`` nearer than the goal and within ``avoid_range_m`` that far from
    # the walking line.
    clearance_m: float | None = None
    avoid_range_m: float = 2.0
    # At the goal (its stop distance reached) a goal off the heading is faced by turning in place; a turning step
    # that would land an ankle nearer the goal than ``goal_clearance_m`` (m) closes the feet instead, so that the
    # next swing does not sweep a shank into the object. None: always face it.
    goal_clearance_m: float | None = None
    # Where the stop distance is measured from: the torso (False), or the point on the walking line level with the
    # stance foot (True), where the torso comes to stand once the closing step has brought the feet side by side.
    # Measured from the torso, the last step's landing and the closing step carry the body half a step past its aim:
    # the experiment's quasi-static walker aimed at 0.40 m, stopped at 0.27-0.28 m, and its leading toe (0.14 m ahead
    # of the ankle) touched the target on 190 of the 462 strides that reached one (seeds 0-9 at a038e61).
    stop_from_feet: bool = False

    def __post_init__(self) -> None:
        for name in ("stop_distance_m", "settle_s", "stand_s", "turn_in_place_deg", "avoid_range_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"walker.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("clearance_m", "goal_clearance_m"):
            if getattr(self, name) is not None and not getattr(self, name) > 0:
                raise ValueError(f"walker.{name} must be None or positive, got {getattr(self, name)!r}")
        if self.horizon_steps < 1:
            raise ValueError(f"walker.horizon_steps must be >= 1, got {self.horizon_steps!r}")


class Walker:
    """Turns a goal position into steps and steps into per-tick joint references with feedback."""

    def __init__(self, config: WalkerConfig, control_dt: float, variant: str = DEFAULT_VARIANT) -> None:
        self.config = config
        self.dt = control_dt
        self.variant = variant
        self.pg = gait.PatternGenerator(config.gait, control_dt, variant)
        self.goal: np.ndarray | None = None
        self.search = False  # with no goal: turn in place (looking for one) instead of standing
        self.obstacles: list = []  # floor xy of the objects that are not the goal (steered around: clearance_m)
        self.steps_taken = 0
        self.plan: gait.StepPlan | None = None
        # Optional callable set by the caller (the experiment loop), asked at a step's hold tick (its planned
        # touch-down; a quasi-static step's ``plan.hold``): True holds the schedule there (Table 3's landing timing,
        # waiting for the swing leg's agents); False on a quasi-static step: the caller has moved the swing leg's
        # hip, knee and ankle itself, and the schedule skips to the lowering; None: the pattern plays the swing.
        self.landing_wait = None
        names = gait.body.joint_names(variant)
        self._ankle_cols = ({leg: (names.index(f"{leg}_ankle_pitch"), names.index(f"{leg}_ankle_roll"))
                             for leg in ("left", "right")} if "left_ankle_roll" in names else None)
        self._sag: stance.SagCompensation | None = None  # built at the first reset, from the model
        self.balance = stance.StanceBalance()
        self.leveller = stance.SoleLeveller()
        self.foot_force = stance.FootForceControl()
        self.sag_deg = np.zeros(len(names))  # the last tick's sag compensation (deg per joint; whoever else
        # commands a servo adds it too)
        self._balanced: tuple[str, str] | None = None  # (stance, swing) legs the corrections are on

    # --- lifecycle ------------------------------------------------------------------------------------------
    def reset(self, physics) -> None:
        """Start from the robot's current pose: blend into the planned standing posture over ``settle_s``."""
        if physics.joint_names() != self.pg.joints:
            raise ValueError(f"walker variant {self.variant!r} does not match the physics' joints")
        if physics.hip_offset() != self.pg.hip_offset_m:  # plan for the body at hand (see body.Design)
            self.pg = gait.PatternGenerator(self.config.gait, self.dt, self.variant, hip_offset_m=physics.hip_offset())
        self.ctl = controllers.OnlineControllers(self.config.controllers, physics, self.config.gait.omega, self.dt)
        if self.static and self._sag is None:  # built from the model once (a checkpoint writes its fields back)
            self._sag = stance.SagCompensation(physics.model.ptr, self.variant)
        self._com = physics.center_of_mass()[:2]
        self._swing = "right"
        self._length = 0.0  # length of the last walking step
        self._closed = True  # feet side by side (no closing step owed)
        n = max(1, int(round(self.config.settle_s / self.dt)))
        stand = self.pg.plan(self._feet(physics), [], self._com, stand_ticks=n, jacobians=self._jacobians)
        start = physics.joint_angle_array()
        blend = gait.smooth(np.arange(1, n + 1) / n)[:, None]
        settle = dataclasses.replace(stand, joints_deg=start + (stand.joints_deg - start) * blend)
        self._start(settle)

    @property
    def _jacobians(self) -> bool:
        return self.config.controllers.needs_jacobians  # plans leave out what no controller on reads

    def _start(self, plan: gait.StepPlan) -> None:
        self.plan = plan
        self.ctl.start(plan)

    @property
    def step_length(self) -> float:
        """Forward length of the step being walked (m); 0 for turning in place, closing steps and stands."""
        return self._length if self.plan is not None and self.plan.swing_leg is not None else 0.0

    @property
    def plans_next(self) -> bool:
        """True when the next call plans a new step (or stand): the goal set before it is the one that steers it."""
        return self.plan is None or self.ctl.done

    @property
    def standing(self) -> bool:
        """True while the robot stands in double support with nothing planned."""
        return self.plan is not None and self.plan.swing_leg is None and self._closed

    # --- per tick -------------------------------------------------------------------------------------------
    def __call__(self, physics) -> np.ndarray:
        """Return the joint references (deg) for the next control tick."""
        if self.plan is None:
            raise RuntimeError("Walker.reset(physics) must be called before the first tick")
        if self.ctl.done:
            self._com = physics.center_of_mass()[:2] if self.config.com_from_sensors else self.plan.com[-1]
            self._next(physics)
        ref = self.ctl.step(physics, self.landing_wait)
        if self.static:
            self._hold(physics, ref)
        return ref

    def _hold(self, physics, ref: np.ndarray) -> None:
        """Quasi-static steps: every servo target adds its sag (``stance.SagCompensation``), and in single support
        the stance ankle's pitch and roll carry the CoM over the plan's resting point (``stance.StanceBalance``);
        after touch-down that correction fades out."""
        plan, k, cfg = self.plan, self.ctl.played, self.config
        if cfg.sag_compensation:
            share = stance.load_share(stance.contact_loads(physics))
            self.sag_deg = self._sag.offsets_deg(physics, share)
            ref += self.sag_deg
        if cfg.foot_force and plan.jac_foot_up is not None:
            self._foot_force(physics, ref, plan, k)
        if self._ankle_cols is None or not cfg.stance_balance:
            return
        if plan.swing_leg is not None and plan.lift <= k < plan.land and not self.ctl.touched:
            self._balanced = (plan.stance_leg, plan.swing_leg)
            pitch_roll = self.balance.update(physics, plan.stance_leg, plan.com[k], self.dt)
            level = self.leveller.update(physics, plan.swing_leg, self.dt)
        elif self._balanced is not None:  # after touch-down both fade out
            pitch_roll, level = self.balance.fade(self.dt), self.leveller.fade(self.dt)
        else:
            return
        stance_leg, swing_leg = self._balanced
        ref[self._ankle_cols[stance_leg][0]] += pitch_roll[0]
        ref[self._ankle_cols[stance_leg][1]] += pitch_roll[1]
        ref[self._ankle_cols[swing_leg][1]] += level
        if not pitch_roll.any() and level == 0.0:
            self._balanced = None

    def _foot_force(self, physics, ref: np.ndarray, plan: gait.StepPlan, k: int) -> None:
        """Quasi-static steps in double support: the feet's heights share the load as the plan's CoM does
        (``stance.FootForceControl``); in single support the offset fades out."""
        double = plan.swing_leg is None or k < plan.lift or self.ctl.touched
        if double:
            feet = self._feet(physics)
            share = stance.planned_share(plan.com[k], feet["left"].sole(), feet["right"].sole())
            dz = self.foot_force.update(stance.contact_loads(physics), share, self.dt)
        else:
            dz = self.foot_force.fade(self.dt)
        per_leg = len(ref) // 2
        ref[:per_leg] += plan.jac_foot_up[k, :per_leg] * (dz / 2)
        ref[per_leg:] -= plan.jac_foot_up[k, per_leg:] * (dz / 2)

    @property
    def schedule_tick(self) -> int:
        """Index into ``plan`` of the tick the last call returned (repeated while the schedule waits)."""
        return self.ctl.played

    # --- between steps --------------------------------------------------------------------------------------
    def _feet(self, physics) -> dict:
        return {leg: gait.Foot(float(p[0]), float(p[1]), yaw) for leg, (p, yaw) in physics.foot_poses().items()}

    def _next(self, physics) -> None:
        """Plan the next step toward the goal, a closing step, or a stand."""
        feet = self._feet(physics)
        steps, closing = self._horizon(feet, physics)
        if steps:
            plan = (self.pg.plan_static(feet, steps[0], self._com, jacobians=self._jacobians) if self.static else
                    self.pg.plan(feet, steps, self._com, lean0=physics.torso_pitch_roll()[1],
                                 jacobians=self._jacobians))
            self._closed = closing
            self._length = 0.0 if closing else _step_length(feet, steps[0])
            self._swing = gait.other_leg(self._swing)
            self.steps_taken += 1
        else:
            plan = self._stand(feet, max(1, int(round(self.config.stand_s / self.dt))), physics.torso_pitch_roll()[1])
            self._length = 0.0
        self._start(plan)

    @property
    def static(self) -> bool:
        """Whether the walker plans the elastic, quasi-static steps (``gait.GaitConfig.support``)."""
        return self.config.gait.support == "static"

    def _stand(self, feet: dict, ticks: int, lean0: float) -> gait.StepPlan:
        if self.static:
            return self.pg.plan_static(feet, None, self._com, stand_ticks=ticks, jacobians=self._jacobians)
        return self.pg.plan(feet, [], self._com, stand_ticks=ticks, lean0=lean0, jacobians=self._jacobians)

    def _horizon(self, feet: dict, physics) -> tuple[list[tuple[str, gait.Foot]], bool]:
        """Return up to ``horizon_steps`` (swing leg, landing) steps toward the goal ([] to stand) and whether the
        first is the closing step that brings the feet side by side."""
        cfg, g = self.config, self.config.gait
        heading = gait.mean_yaw(feet)
        if self.goal is None and self.search:  # turn in place, to the left, until a goal appears
            steps, leg, feet_h = [], self._swing, dict(feet)
            turn = math.radians(g.max_turn_per_step_deg)
            for _ in range(cfg.horizon_steps):  # the preview keeps turning: a one-step preview plans a stop
                stance = feet_h[gait.other_leg(leg)]
                landing = self.pg.foothold(stance, leg, gait.wrap_angle(gait.mean_yaw(feet_h) + turn), 0.0)
                steps.append((leg, landing))
                feet_h[leg] = landing
                leg = gait.other_leg(leg)
            return steps, False
        if self.goal is None:
            return (self._closing(feet), True) if not self._closed else ([], True)
        pos = physics.torso_position()[:2]
        delta = np.asarray(self.goal[:2]) - pos
        direction, distance = math.atan2(delta[1], delta[0]), float(np.hypot(*delta))
        clearance = cfg.clearance_m  # (None, straight at the goal, in a config restored from an older checkpoint)
        if clearance is not None and self.obstacles:
            direction = steering.clear_direction(pos, direction, distance, self.obstacles, heading, clearance,
                                                 cfg.avoid_range_m)
        bearing = gait.wrap_angle(direction - heading)
        remaining = distance - cfg.stop_distance_m
        if cfg.stop_from_feet:  # (a config restored from an older checkpoint reads the class's False)
            stance = feet[gait.other_leg(self._swing)]
            remaining -= (stance.x - pos[0]) * math.cos(direction) + (stance.y - pos[1]) * math.sin(direction)
        facing = abs(bearing) <= math.radians(10.0)
        if remaining <= 0.03 and (facing or remaining <= 0.0):
            return (self._closing(feet), True) if not self._closed else ([], True)
        at_goal = remaining <= 0.03
        steps, leg, feet_h, length_prev = [], self._swing, dict(feet), self._length
        for _ in range(cfg.horizon_steps):
            if remaining <= 0.03 and abs(bearing) <= math.radians(10.0):
                stance = feet_h[gait.other_leg(leg)]  # the preview ends with the closing step, then standing
                steps.append((leg, self.pg.foothold(stance, leg, stance.yaw, 0.0)))
                break
            turn_max = math.radians(g.max_turn_per_step_deg)
            turn = max(-turn_max, min(turn_max, bearing))
            in_place = abs(bearing) > math.radians(cfg.turn_in_place_deg) or remaining <= 0.03
            length = 0.0 if in_place else min(g.step_length_m, remaining, length_prev + 0.075)
            length *= max(0.0, 1.0 - abs(turn) / math.radians(30.0))
            stance = feet_h[gait.other_leg(leg)]
            landing = self.pg.foothold(stance, leg, gait.wrap_angle(gait.mean_yaw(feet_h) + turn), length)
            steps.append((leg, landing))
            feet_h[leg] = landing
            bearing -= turn
            remaining -= length
            length_prev = length
            leg = gait.other_leg(leg)
        near = cfg.goal_clearance_m  # (a config restored from an older checkpoint reads the class's None)
        if at_goal and near is not None and math.dist((steps[0][1].x, steps[0][1].y), self.goal[:2]) < near:
            return (self._closing(feet), True) if not self._closed else ([], True)
        return steps, False

    def _closing(self, feet: dict) -> list[tuple[str, gait.Foot]]:
        """Return the step that brings the feet side by side (then the robot stands)."""
        stance = feet[gait.other_leg(self._swing)]
        return [(self._swing, self.pg.foothold(stance, self._swing, stance.yaw, 0.0))]


def _step_length(feet: dict, step: tuple[str, gait.Foot]) -> float:
    """Forward distance of a landing ahead of the stance foot along its heading (m)."""
    leg, landing = step
    stance = feet[gait.other_leg(leg)]
    return (landing.x - stance.x) * math.cos(landing.yaw) + (landing.y - stance.y) * math.sin(landing.yaw)

