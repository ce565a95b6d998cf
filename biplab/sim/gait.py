"""ZMP-based pattern generator for the paper's five-stage walking cycle.

A *step* moves one foot; a *stride* is two steps (right foot, then left foot), so each leg swings once per stride.
Each step runs the paper's five stages (Figure 3): 1 double support, 2 weight shift toward the stance foot (still
double support), 3 single support while the other leg swings, 4 heel strike (the swing foot descends and lands),
5 double support.

The centre of mass follows the cart-table model (eq. 3). The ZMP reference is laid on the footholds over a horizon
of steps (on the stance sole in single support, moving between the soles in double support); the divergent
component of motion xi = c + c'/omega is integrated backward from the end of the horizon,
xi_k = p_k + (xi_{k+1} - p_k) e^{-omega dt}, and the CoM forward, c' = omega (xi - c), so that
c - c''/omega^2 equals the ZMP reference exactly and the weight shift precedes each step by itself. The pelvis
follows the CoM and tilts toward the stance side so both hip rolls stay in Table 2's abduction-only range; joint
references come from closed-form leg IK, with the ankles keeping the soles level (fully only where an ankle roll
exists: the 12-DOF variant). ``GaitConfig(lateral="sway")`` instead keeps the hips over the feet and leans the torso on
the stance hip roll (studied for the 10-DOF body: ``python -m biplab.sim.study``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from biplab.sim import body, kinematics

GRAVITY = 9.81  # m/s^2
SOLE_FORWARD_M = 0.02  # the sole's centre lies this far ahead of the ankle
STAGE_NAMES = {1: "double_support", 2: "weight_shift", 3: "single_support", 4: "heel_strike",
               5: "double_support_end"}
HORIZON_TAIL_TICKS = 200  # standing ZMP appended after the horizon so the DCM ends at rest
# Defaults of the GaitConfig fields left None, per lateral strategy. "shift" (both bodies' default): the pelvis shifts
# sideways over the stance foot with the feet a little wider than the hips; the 12-DOF body's ankle rolls let its legs
# lean, the 10-DOF body's soles tilt instead. "sway" (studied for the 10-DOF body, see biplab.sim.study): the feet stay
# under the hips (a flat sole holds its leg vertical in the frontal plane), the single-support ZMP is planned on the
# inner part of the sole, and the CoM's small lateral swing comes from the stance hip roll leaning the torso.
LATERAL_DEFAULTS = {
    "shift": {"foot_half_width_m": 0.085, "zmp_inset_m": 0.0, "double_support_ratio": 0.2},
    "sway": {"foot_half_width_m": "hip_offset", "zmp_inset_m": 0.03, "double_support_ratio": 0.1},
}
LATERAL_STRATEGIES = tuple(LATERAL_DEFAULTS)


@dataclasses.dataclass(frozen=True)
class GaitConfig:
    """Walking-pattern parameters (SI units; angles in degrees)."""

    step_period_s: float = 0.8  # one step (half a stride)
    double_support_ratio: float | None = None  # share of a step with both feet down (stages 1-2 and 5)
    stride_length_m: float = 0.30  # two steps
    foot_half_width_m: float | None = None  # each foot's centre line from the walking line
    zmp_inset_m: float | None = None  # single-support ZMP reference: this far from the sole centre toward the midline
    lateral: str | None = None  # "shift": the pelvis moves over the stance foot; "sway": the torso leans (hips fixed)
    sway_from_measured_lean: bool = False  # sway: each plan's lean starts from the measured one (else from the CoM)
    swing_height_m: float = 0.05  # foot clearance at mid-swing
    hip_height_m: float = 0.74  # hip joints above the floor (crouched: the knees stay bent)
    com_height_m: float = 0.70  # z_c of the cart-table model
    com_forward_of_pelvis_m: float = 0.034  # the CoM's lead over the hip line when standing (measured)
    torso_lever_m: float = 0.095  # CoM shift per radian of pelvis tilt (torso mass share x its CoM height)
    torso_pitch_deg: float = 0.0  # forward lean of the torso while walking
    max_turn_per_step_deg: float = 15.0  # hip-yaw heading change allowed in one step

    def resolved(self, hip_offset_m: float = body.HIP_OFFSET_Y) -> "GaitConfig":
        """Return this config with every unset (None) field filled with its lateral strategy's default ("shift"
        unless set; "hip_offset": the body's hip offset, feet under the hips)."""
        lateral = self.lateral or "shift"
        defaults = {k: hip_offset_m if v == "hip_offset" else v for k, v in LATERAL_DEFAULTS[lateral].items()}
        defaults["lateral"] = lateral
        return dataclasses.replace(self, **{k: v for k, v in defaults.items() if getattr(self, k) is None})

    def __post_init__(self) -> None:
        for name in ("step_period_s", "stride_length_m", "swing_height_m", "hip_height_m",
                     "com_height_m", "max_turn_per_step_deg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"gait.{name} must be positive, got {getattr(self, name)!r}")
        if self.lateral is not None and self.lateral not in LATERAL_STRATEGIES:
            raise ValueError(f"gait.lateral must be one of {LATERAL_STRATEGIES}, got {self.lateral!r}")
        if self.foot_half_width_m is not None and not self.foot_half_width_m > 0:
            raise ValueError(f"gait.foot_half_width_m must be positive, got {self.foot_half_width_m!r}")
        if self.zmp_inset_m is not None and not 0.0 <= self.zmp_inset_m < body.FOOT_WIDTH / 2:
            raise ValueError(f"gait.zmp_inset_m must be in [0, {body.FOOT_WIDTH / 2:g}), got {self.zmp_inset_m!r}")
        if self.double_support_ratio is not None and not 0.0 < self.double_support_ratio < 0.8:
            raise ValueError(f"gait.double_support_ratio must be in (0, 0.8), got {self.double_support_ratio!r}")
        if self.hip_height_m >= body.THIGH_LENGTH + body.SHANK_LENGTH + body.FOOT_HEIGHT:
            raise ValueError(f"gait.hip_height_m must leave the knees bent (< 0.86 m), got {self.hip_height_m!r}")

    @property
    def step_length_m(self) -> float:
        """Forward distance between consecutive footholds."""
        return self.stride_length_m / 2.0

    @property
    def omega(self) -> float:
        """Natural frequency of the cart-table pendulum, sqrt(g / z_c) (1/s)."""
        return math.sqrt(GRAVITY / self.com_height_m)


@dataclasses.dataclass(frozen=True)
class Foot:
    """A foothold: ankle position on the floor plane (x, y, m) and yaw (rad)."""

    x: float
    y: float
    yaw: float

    def sole(self) -> np.ndarray:
        """Return the sole centre (x, y)."""
        return np.array([self.x + SOLE_FORWARD_M * math.cos(self.yaw), self.y + SOLE_FORWARD_M * math.sin(self.yaw)])


@dataclasses.dataclass(frozen=True)
class StepPlan:
    """References for one step (or a stand) at the control rate: N ticks."""

    swing_leg: str | None  # None: standing in double support
    joints_deg: np.ndarray  # (N, J) joint references, paper convention, ``body.joint_names(variant)`` order
    jac_forward: np.ndarray | None  # (N, J) d(reference)/d(pelvis shift forward), deg/m; None: planned without
    jac_lateral: np.ndarray | None  # (N, J) d(reference)/d(pelvis shift left), deg/m; None: planned without
    stage: np.ndarray  # (N,) 1..5, see STAGE_NAMES
    zmp_ref: np.ndarray  # (N, 2) planned ZMP, world
    com: np.ndarray  # (N, 2) planned CoM
    dcm: np.ndarray  # (N, 2) planned divergent component of motion
    pelvis: np.ndarray  # (N, 3) planned pelvis x, y, yaw
    tilt_rate: np.ndarray  # (N,) planned pelvis tilt rate toward its left (rad/s)
    midline: np.ndarray  # (N, 2) midpoint of the two ankles (world)
    pelvis_lateral: np.ndarray  # (N,) planned pelvis offset left of the midline (m; sway: the lean's CoM offset)
    com_lateral: np.ndarray  # (N,) planned CoM offset to the left of the midline (m)
    lift: int  # tick index at which the swing foot leaves the floor
    land: int  # tick index at which it is planned down
    feet_end: dict  # leg -> Foot after the step

    @property
    def stance_leg(self) -> str | None:
        """The leg that carries the body, None when standing."""
        return None if self.swing_leg is None else other_leg(self.swing_leg)

    @property
    def n(self) -> int:
        """Number of ticks."""
        return len(self.stage)


def other_leg(leg: str) -> str:
    """Return the other leg's name."""
    return "left" if leg == "right" else "right"


def _stages(n: int, lift: int, land: int, stepping: bool) -> np.ndarray:
    """The paper's stage (1-5, ``STAGE_NAMES``) of each of a plan's ``n`` ticks; a stand is all stage 1."""
    stage = np.ones(n, dtype=np.int8)
    if stepping:
        k = np.arange(n)
        stage[(k >= lift // 2)] = 2
        stage[k >= lift] = 3
        stage[k >= land - max(1, (land - lift) // 4)] = 4
        stage[k >= land] = 5
    return stage


def smooth(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 0 -> 1 over tau in [0, 1]."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def wrap_angle(angle: float) -> float:
    """Return ``angle`` wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def mean_yaw(feet: dict) -> float:
    """Return the circular mean of the two feet's yaws (rad)."""
    a, b = feet["left"].yaw, feet["right"].yaw
    return math.atan2(math.sin(a) + math.sin(b), math.cos(a) + math.cos(b))


class PatternGenerator:
    """Plans steps from footholds: ZMP reference, cart-table CoM, pelvis, swing foot and joint references."""

    def __init__(self, config: GaitConfig, control_dt: float, variant: str = "10dof",
                 knee_range: str = "table2", hip_offset_m: float = body.HIP_OFFSET_Y) -> None:
        if control_dt <= 0:
            raise ValueError(f"control_dt must be positive, got {control_dt!r}")
        self.joints = body.joint_names(variant)  # validates the variant
        self.config = config.resolved(hip_offset_m)
        self.hip_offset_m = hip_offset_m
        self.dt = control_dt
        self.variant = variant
        self.sway = self.config.lateral == "sway"  # lateral CoM from torso lean, not a pelvis shift
        ranges = body.joint_ranges(knee_range, variant)
        self._lower = np.array([ranges[n][0] for n in self.joints])
        self._upper = np.array([ranges[n][1] for n in self.joints])

    def ticks_per_step(self) -> int:
        """Control ticks in one step."""
        return max(4, int(round(self.config.step_period_s / self.dt)))

    def foothold(self, stance: Foot, swing_leg: str, heading: float, step_length: float) -> Foot:
        """Return where ``swing_leg`` lands: ``step_length`` ahead of the stance ankle along ``heading``, two
        foot half-widths to its side."""
        side = 1.0 if swing_leg == "left" else -1.0
        c, s = math.cos(heading), math.sin(heading)
        lateral = side * 2.0 * self.config.foot_half_width_m
        return Foot(stance.x + c * step_length - s * lateral, stance.y + s * step_length + c * lateral, heading)

    # --- the ZMP reference and the cart-table CoM ----------------------------------------------------------
    def _zmp_profile(self, feet: dict, steps: list[tuple[str, Foot]], stand_ticks: int) -> np.ndarray:
        n = self.ticks_per_step()
        n_ds = max(1, int(round(self.config.double_support_ratio * n / 2)))
        feet = dict(feet)
        out = []
        t = np.arange(n) + 1
        inset = self.config.zmp_inset_m
        for swing, landing in steps:
            start = (feet["left"].sole() + feet["right"].sole()) / 2
            stance = feet[other_leg(swing)]
            toward = 1.0 if swing == "left" else -1.0  # the midline lies on the swing leg's side
            on_stance = stance.sole() + inset * toward * np.array([-math.sin(stance.yaw), math.cos(stance.yaw)])
            feet[swing] = landing
            end = (feet["left"].sole() + feet["right"].sole()) / 2
            seg = start + (on_stance - start) * np.clip(t / n_ds, 0, 1)[:, None]
            late = t > n - n_ds
            seg[late] = (on_stance + (end - on_stance) * np.clip((t - (n - n_ds)) / n_ds, 0, 1)[:, None])[late]
            out.append(seg)
        mid = (feet["left"].sole() + feet["right"].sole()) / 2
        out.append(np.tile(mid, (stand_ticks + HORIZON_TAIL_TICKS, 1)))
        return np.concatenate(out)

    def _com_from_zmp(self, zmp: np.ndarray, com0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the CoM and DCM (N, 2) for a ZMP reference (N, 2) and the starting CoM.

        Discrete cart-table solution with e = exp(-omega dt): backward xi_k = p_k + (xi_{k+1} - p_k) e from
        xi_{N-1} = p_{N-1} (the bounded DCM), forward c_k = xi_k + (c_{k-1} - xi_k) e from c_{-1} = com0. Both
        recursions are unrolled into weighted cumulative sums, so the plan costs no Python loop per tick.
        """
        e = math.exp(-self.config.omega * self.dt)
        n = len(zmp)
        k = np.arange(n, dtype=float)[:, None]
        # xi_k = (1 - e) sum_{j=k}^{n-2} e^(j-k) p_j + e^(n-1-k) p_{n-1}
        weighted = np.zeros_like(zmp)
        weighted[:-1] = (e ** k[:-1]) * zmp[:-1]
        tail = np.cumsum(weighted[::-1], axis=0)[::-1]
        xi = (1.0 - e) * e ** (-k) * tail + e ** (n - 1 - k) * zmp[-1]
        # c_k = (1 - e) sum_{j=0}^{k} e^(k-j) xi_j + e^(k+1) c0
        head = np.cumsum(e ** (-k) * xi, axis=0)
        com = (1.0 - e) * e**k * head + e ** (k + 1) * np.asarray(com0, dtype=float)
        return com, xi

    # --- one step --------------------------------------------------------------------------------------------
    def plan(self, feet: dict, steps: list[tuple[str, Foot]], com0: np.ndarray,
             stand_ticks: int | None = None, lean0: float = 0.0, jacobians: bool = True) -> StepPlan:
        """Plan the first of ``steps`` (a horizon of (swing leg, landing)), or a stand of ``stand_ticks``.

        ``feet`` are the current footholds (measured), ``com0`` the CoM (x, y) the plan starts from and ``lean0``
        the torso's measured lean toward its left (rad): the sway strategy continues from it. ``jacobians=False``
        leaves out the references' pelvis-shift Jacobians (two thirds of the plan's cost; only the ZMP compensator
        and the pelvis swing controller read them): ``jac_forward`` and ``jac_lateral`` are then None.
        """
        cfg = self.config
        if steps:
            n = self.ticks_per_step()
            zmp = self._zmp_profile(feet, steps, 0)
            swing, landing = steps[0]
        else:
            if not stand_ticks or stand_ticks <= 0:
                raise ValueError(f"stand_ticks must be positive when no step is planned, got {stand_ticks!r}")
            n = int(stand_ticks)
            zmp = self._zmp_profile(feet, [], n)
            swing, landing = None, None
        com, dcm = self._com_from_zmp(zmp, com0)
        com, dcm, zmp = com[:n], dcm[:n], zmp[:n]
        t = (np.arange(n) + 1) * self.dt
        n_ds = max(1, int(round(cfg.double_support_ratio * n / 2)))
        lift, land = n_ds, n - n_ds

        ankle, foot_yaw, feet_end = self._feet_paths(feet, swing, landing, n, lift, land)
        yaw0, yaw1 = mean_yaw(feet), mean_yaw(feet_end)
        pelvis_yaw = yaw0 + wrap_angle(yaw1 - yaw0) * smooth(t / (n * self.dt))

        # The pelvis follows the CoM in the heading frame; its tilt carries part of the lateral shift.
        c, s = np.cos(pelvis_yaw), np.sin(pelvis_yaw)
        mid_x = (ankle["left"][:, 0] + ankle["right"][:, 0]) / 2
        mid_y = (ankle["left"][:, 1] + ankle["right"][:, 1]) / 2
        com_lateral = -(com[:, 0] - mid_x) * s + (com[:, 1] - mid_y) * c
        if self.sway:  # hips stay over the feet; the stance hip roll leans the torso to carry the CoM
            # The lean that puts the CoM where planned, from the CoM the measured lean leaves at zero lean (no jump
            # in the stance hip roll at the plan's start when the CoM has drifted off the midline).
            lateral = np.zeros(n)
            neutral = com_lateral[0] - cfg.torso_lever_m * lean0 if cfg.sway_from_measured_lean else 0.0
            tilt = (com_lateral - neutral) / cfg.torso_lever_m
        else:  # the pelvis shifts and tilts (the legs lean on their ankle rolls)
            lateral = com_lateral / (1.0 + cfg.torso_lever_m / cfg.hip_height_m)
            tilt = np.arctan2(lateral, cfg.hip_height_m)  # toward the pelvis's left
        forward = (com[:, 0] - mid_x) * c + (com[:, 1] - mid_y) * s - cfg.com_forward_of_pelvis_m
        pelvis = np.column_stack([mid_x + forward * c - lateral * s, mid_y + forward * s + lateral * c, pelvis_yaw])
        pitch = np.full(n, math.radians(cfg.torso_pitch_deg))
        joints = self._references(pelvis, tilt, pitch, ankle, foot_yaw)
        jac_fwd, jac_lat = self._jacobians(joints, pelvis, tilt, pitch, ankle, foot_yaw, lateral) if jacobians \
            else (None, None)
        stage = _stages(n, lift, land, swing is not None)
        return StepPlan(swing, joints, jac_fwd, jac_lat, stage, zmp, com, dcm, pelvis,
                        np.gradient(tilt, self.dt) if n > 1 else np.zeros(n), np.column_stack([mid_x, mid_y]),
                        com_lateral if self.sway else lateral, com_lateral, lift, land, feet_end)

    def _feet_paths(self, feet: dict, swing: str | None, landing: Foot | None, n: int, lift: int,
                    land: int) -> tuple[dict, dict, dict]:
        """Each ankle's path (n, 3) and yaw (n,) over the plan, and the footholds after it: the stance foot stays,
        the swing foot blends from its foothold to the landing between ``lift`` and ``land``, raised by
        ``swing_height_m`` at mid-swing when it moves."""
        ankle = {leg: np.tile([f.x, f.y, body.FOOT_HEIGHT], (n, 1)) for leg, f in feet.items()}
        foot_yaw = {leg: np.full(n, f.yaw) for leg, f in feet.items()}
        feet_end = dict(feet)
        if swing is not None:
            start = feet[swing]
            tau = np.clip((np.arange(n) + 1 - lift) / (land - lift), 0.0, 1.0)
            blend = smooth(tau)
            dyaw = wrap_angle(landing.yaw - start.yaw)
            moving = math.hypot(landing.x - start.x, landing.y - start.y) > 1e-4 or abs(dyaw) > 1e-4
            lift_z = self.config.swing_height_m * np.sin(np.pi * tau) ** 2 if moving else np.zeros(n)
            ankle[swing] = np.column_stack([start.x + (landing.x - start.x) * blend,
                                            start.y + (landing.y - start.y) * blend, body.FOOT_HEIGHT + lift_z])
            foot_yaw[swing] = start.yaw + dyaw * blend
            feet_end[swing] = landing
        return ankle, foot_yaw, feet_end

    def _jacobians(self, joints: np.ndarray, pelvis: np.ndarray, tilt: np.ndarray, pitch: np.ndarray, ankle: dict,
                   foot_yaw: dict, lateral: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Finite-difference Jacobians of the references for the ZMP compensator's pelvis shifts (deg/m): forward,
        and to the left (sway: through the lean)."""
        cfg, n = self.config, len(joints)
        c, s = np.cos(pelvis[:, 2]), np.sin(pelvis[:, 2])
        eps = 0.005  # m
        fwd = np.column_stack([c, s, np.zeros(n)])
        left = np.column_stack([-s, c, np.zeros(n)])
        jac_fwd = (self._references(pelvis + eps * fwd, tilt, pitch, ankle, foot_yaw) - joints) / eps
        if self.sway:
            jac_lat = (self._references(pelvis, tilt + eps / cfg.torso_lever_m, pitch, ankle, foot_yaw)
                       - joints) / eps
        else:
            jac_lat = (self._references(pelvis + eps * left, np.arctan2(lateral + eps, cfg.hip_height_m), pitch,
                                        ankle, foot_yaw) - joints) / eps
        return jac_fwd, jac_lat

    def _references(self, pelvis: np.ndarray, tilt: np.ndarray, pitch: np.ndarray, ankle: dict,
                    foot_yaw: dict) -> np.ndarray:
        """Return joint references (N, J) in degrees for pelvis poses and ankle positions (closed-form IK)."""
        n = len(pelvis)
        rot = kinematics.pelvis_rotation(-tilt, pitch, pelvis[:, 2])  # tilting left is a negative roll about +x
        hip_line = np.column_stack([pelvis[:, :2], np.full(n, self.config.hip_height_m)])
        per_leg = len(self.joints) // 2
        out = np.zeros((n, len(self.joints)))
        for i, leg in enumerate(body.LEGS):
            offset = self.hip_offset_m * (1.0 if leg == "left" else -1.0)
            hip = hip_line + rot @ np.array([0.0, offset, 0.0])
            rel = np.einsum("nji,nj->ni", rot, ankle[leg] - hip)
            leg_yaw = foot_yaw[leg] - pelvis[:, 2]
            leg_yaw = np.arctan2(np.sin(leg_yaw), np.cos(leg_yaw))  # wrapped: headings cross +-180 deg
            angles = kinematics.leg_ik_level_sole(leg, rel, leg_yaw, rot, foot_yaw[leg])
            out[:, i * per_leg:(i + 1) * per_leg] = angles[:, :per_leg]
        return np.clip(out, self._lower, self._upper)  # the servos' ranges win (e.g. no hip adduction)


def home_feet(x: float = 0.0, y: float = 0.0, yaw: float = 0.0, hip_offset_m: float = body.HIP_OFFSET_Y) -> dict:
    """Return the two footholds of a square stance under the hips."""
    c, s = math.cos(yaw), math.sin(yaw)
    d = hip_offset_m
    return {"left": Foot(x - s * d, y + c * d, yaw), "right": Foot(x + s * d, y - c * d, yaw)}
