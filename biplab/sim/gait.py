"""ZMP-based pattern generator for the paper's five-stage walking cycle.

A *step* moves one foot; a *stride* is two steps (right foot, then left foot), so each leg swings once per stride.
Each step runs the paper's five stages (Figure 3): 1 double support, 2 weight shift toward the stance foot (still
double support), 3 single support while the other leg swings, 4 heel strike (the swing foot descends and lands),
5 double support.

The reference comes from the cart-table model (eq. 3, ZMP = CoM - z_c/g * CoM''): sagittally the pelvis moves at a
constant speed within a step, so the ZMP rides with the CoM over the stance foot; laterally the body has no ankle
roll, so the CoM is swung over the stance foot by rolling the pelvis (the paper's pelvis swing), with the amplitude
chosen so that the cart-table ZMP of the swing reaches ``zmp_lateral_target`` inside the stance foot. Each step is
planned as arrays at the control rate and turned into joint references with closed-form inverse kinematics.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biplab.sim import body, kinematics

GRAVITY = 9.81  # m/s^2

STAGE_NAMES = ("double_support", "weight_shift", "single_support", "heel_strike", "double_support_end")


@dataclasses.dataclass(frozen=True)
class GaitConfig:
    """Walking-pattern parameters (SI units; angles in degrees)."""

    step_period_s: float = 0.60  # duration of one step (half a stride)
    double_support_ratio: float = 0.25  # share of a step with both feet down (stages 1-2 and 5)
    stride_length_m: float = 0.30  # two steps
    swing_height_m: float = 0.05  # foot clearance at mid-swing
    hip_height_m: float = 0.78  # hip joints above the floor (crouched: the knees stay bent)
    zmp_lateral_target_m: float = 0.055  # peak lateral ZMP of the swing, from the mid-plane
    max_turn_per_step_deg: float = 15.0  # hip-yaw heading change allowed in one step
    torso_pitch_deg: float = 2.0  # forward lean of the torso (pelvis) while walking
    torso_com_height_m: float = 0.185  # torso centre of mass above the hip line (from the MJCF)
    torso_mass_ratio: float = 12.0 / 23.41  # torso mass over total mass (from the MJCF)

    def __post_init__(self) -> None:
        positive = ("step_period_s", "stride_length_m", "swing_height_m", "hip_height_m", "zmp_lateral_target_m",
                    "max_turn_per_step_deg")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"gait.{name} must be positive, got {getattr(self, name)!r}")
        if not 0.0 < self.double_support_ratio < 0.8:
            raise ValueError(f"gait.double_support_ratio must be in (0, 0.8), got {self.double_support_ratio!r}")
        if self.hip_height_m >= body.THIGH_LENGTH + body.SHANK_LENGTH + body.FOOT_HEIGHT:
            raise ValueError(f"gait.hip_height_m must leave the knees bent (< 0.86 m), got {self.hip_height_m!r}")

    @property
    def step_length_m(self) -> float:
        """Forward distance between consecutive footholds."""
        return self.stride_length_m / 2.0

    @property
    def sway_amplitude_rad(self) -> float:
        """Pelvis roll amplitude whose cart-table ZMP swing peaks at ``zmp_lateral_target_m``."""
        omega = math.pi / self.step_period_s  # the sway is a half sine per step
        z_c = self.hip_height_m + self.torso_com_height_m * self.torso_mass_ratio
        lever = self.torso_com_height_m * self.torso_mass_ratio  # CoM shift per radian of pelvis roll
        com_amplitude = self.zmp_lateral_target_m / (1.0 + omega**2 * z_c / GRAVITY)
        return float(np.arcsin(min(com_amplitude / lever, 0.5)))


@dataclasses.dataclass(frozen=True)
class Foot:
    """A foothold: ankle position on the floor plane (x, y) and yaw (rad)."""

    x: float
    y: float
    yaw: float


@dataclasses.dataclass(frozen=True)
class StepPlan:
    """References for one step at the control rate (N ticks)."""

    swing_leg: str
    joints_deg: np.ndarray  # (N, 10) paper-convention joint references, body.JOINTS order
    stage: np.ndarray  # (N,) 1..5
    zmp_ref: np.ndarray  # (N, 2) planned ZMP (world x, y)
    pelvis: np.ndarray  # (N, 3) planned pelvis position
    sway: np.ndarray  # (N,) planned lateral pelvis tilt toward +y (rad)
    landing: Foot  # where the swing foot lands


def _smooth(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 0 -> 1 over tau in [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


class PatternGenerator:
    """Plans steps from footholds; owns the feet's and the pelvis's planned state between steps."""

    def __init__(self, config: GaitConfig, control_dt: float, left: Foot, right: Foot,
                 knee_range: str = "table2") -> None:
        if control_dt <= 0:
            raise ValueError(f"control_dt must be positive, got {control_dt!r}")
        self.config = config
        self.dt = control_dt
        self.feet = {"left": left, "right": right}
        ranges = body.joint_ranges(knee_range)
        self._lower = np.array([ranges[n][0] for n in body.JOINTS])
        self._upper = np.array([ranges[n][1] for n in body.JOINTS])

    @property
    def heading(self) -> float:
        """Mean yaw of the two feet (rad)."""
        a, b = self.feet["left"].yaw, self.feet["right"].yaw
        return math.atan2(math.sin(a) + math.sin(b), math.cos(a) + math.cos(b))

    def n_ticks(self) -> int:
        """Control ticks in one step."""
        return max(4, int(round(self.config.step_period_s / self.dt)))

    def landing_for(self, swing_leg: str, step_length: float, heading: float) -> Foot:
        """Return the foothold of a step of ``step_length`` along ``heading`` with the other foot in stance.

        The new foot lands two hip offsets to the side of the stance foot and ``step_length`` ahead of it along
        the new heading, so that the pelvis midpoint advances by ``step_length`` per step.
        """
        stance = self.feet["right" if swing_leg == "left" else "left"]
        side = 1.0 if swing_leg == "left" else -1.0
        c, s = math.cos(heading), math.sin(heading)
        lat = 2.0 * body.HIP_OFFSET_Y * side
        return Foot(stance.x + c * step_length - s * lat, stance.y + s * step_length + c * lat, heading)

    def plan_step(self, swing_leg: str, landing: Foot, stand_still: bool = False) -> StepPlan:
        """Plan one step that moves ``swing_leg`` to ``landing``; ``stand_still`` plans a step in place, no sway."""
        cfg = self.config
        n = self.n_ticks()
        t = (np.arange(n) + 1) * self.dt  # references for the end of each tick
        period = n * self.dt
        stance_leg = "right" if swing_leg == "left" else "left"
        stance, start = self.feet[stance_leg], self.feet[swing_leg]
        t_ds = cfg.double_support_ratio * period
        lift, land = t_ds / 2.0, period - t_ds / 2.0
        tau = np.clip((t - lift) / (land - lift), 0.0, 1.0)
        blend = _smooth(tau)

        # Swing foot: minimum-jerk in the plane, a sin^2 bump in height, yaw blended to the landing yaw.
        dyaw = math.atan2(math.sin(landing.yaw - start.yaw), math.cos(landing.yaw - start.yaw))
        swing_xy = np.stack([start.x + (landing.x - start.x) * blend, start.y + (landing.y - start.y) * blend], -1)
        moving = not (stand_still or (abs(landing.x - start.x) < 1e-9 and abs(landing.y - start.y) < 1e-9
                                      and abs(dyaw) < 1e-9))
        swing_z = cfg.swing_height_m * np.sin(np.pi * tau) ** 2 if moving else np.zeros(n)
        swing_yaw = start.yaw + dyaw * blend

        # Pelvis: linear between the double-support midpoints (constant speed: ZMP rides with the CoM).
        mid0 = np.array([(stance.x + start.x) / 2, (stance.y + start.y) / 2])
        mid1 = np.array([(stance.x + landing.x) / 2, (stance.y + landing.y) / 2])
        frac = (t / period)[:, None]
        pelvis_xy = mid0 + (mid1 - mid0) * frac
        yaw0 = _mean_angle(stance.yaw, start.yaw)
        yaw1 = _mean_angle(stance.yaw, landing.yaw)
        pelvis_yaw = yaw0 + math.atan2(math.sin(yaw1 - yaw0), math.cos(yaw1 - yaw0)) * _smooth(t / period)

        side = 1.0 if stance_leg == "left" else -1.0  # stance side (+y for the left foot)
        sway = side * (0.0 if stand_still else cfg.sway_amplitude_rad) * np.sin(np.pi * t / period)
        roll = -sway  # tilting the top toward +y is a negative roll about +x
        pitch = np.full(n, math.radians(cfg.torso_pitch_deg))
        rot = kinematics.pelvis_rotation(roll, pitch, pelvis_yaw)
        pelvis = np.column_stack([pelvis_xy, np.full(n, cfg.hip_height_m)])

        joints = np.zeros((n, len(body.JOINTS)))
        ankle_world = {
            stance_leg: np.column_stack([np.full(n, stance.x), np.full(n, stance.y), np.full(n, body.FOOT_HEIGHT)]),
            swing_leg: np.column_stack([swing_xy, body.FOOT_HEIGHT + swing_z]),
        }
        foot_yaw = {stance_leg: np.full(n, stance.yaw), swing_leg: swing_yaw}
        for leg_index, leg in enumerate(body.LEGS):
            lat = body.HIP_OFFSET_Y * (1.0 if leg == "left" else -1.0)
            hip_world = pelvis + rot @ np.array([0.0, lat, 0.0])
            rel = np.einsum("nji,nj->ni", rot, ankle_world[leg] - hip_world)
            leg_yaw = foot_yaw[leg] - pelvis_yaw
            geo = kinematics.leg_ik(rel, leg_yaw, -pitch)
            joints[:, leg_index * 5:(leg_index + 1) * 5] = kinematics.to_paper(leg, geo)
        # Joint limits win: e.g. the swing hip cannot adduct (Table 2 hip roll is 0..40), so the swing leg rolls
        # with the pelvis and its foot swings a little outward.
        joints = np.clip(joints, self._lower, self._upper)

        stage = np.full(n, 3)
        stage[t <= lift / 2] = 1
        stage[(t > lift / 2) & (t <= lift)] = 2
        stage[(t > land - 0.25 * (land - lift)) & (t <= land)] = 4
        stage[t > land] = 5
        support = np.array([stance.x, stance.y])
        zmp_ref = np.where((stage == 3)[:, None] | (stage == 4)[:, None], support, pelvis_xy)
        self.feet[swing_leg] = landing
        return StepPlan(swing_leg, joints, stage, zmp_ref, pelvis, sway, landing)


def _mean_angle(a: float, b: float) -> float:
    return math.atan2(math.sin(a) + math.sin(b), math.cos(a) + math.cos(b))


def home_feet(x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> tuple[Foot, Foot]:
    """Return the two footholds of a square stance under the hips."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = body.HIP_OFFSET_Y
    return Foot(x - s * d, y + c * d, yaw), Foot(x + s * d, y - c * d, yaw)
