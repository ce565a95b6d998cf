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
class StaticSwing:
    """The elastic, quasi-static step of ``PatternGenerator.plan_static`` (SI units; angles in degrees)."""

    shift_s: float = 1.4  # double support: the CoM from rest to rest over the stance sole
    # the swing's phases: lift the foot, swing the hip, extend the knee, set the ankle, lower the foot
    phases_s: tuple[float, float, float, float, float] = (0.5, 0.5, 0.5, 0.5, 0.5)
    settle_ticks: int = 2  # ticks after the planned touch-down
    com_inset_m: float = 0.0  # the CoM rests this far from the stance sole's centre toward the other foot
    hip_lift_deg: float = 0.0  # the lift's hip flexion
    knee_lift_deg: float = 32.0  # the lift's knee flexion (raises the foot behind the body)
    toe_up_deg: float = 18.0  # the sole's toes-up tilt through the swing, taken out by the ankle before lowering
    prelanding_m: float = 0.045  # the ankle's height above its landing when the foot is lowered

    def __post_init__(self) -> None:
        if not (self.shift_s > 0 and len(self.phases_s) == 5 and all(x > 0 for x in self.phases_s)):
            raise ValueError(f"gait.static: shift_s and the five phases_s must be positive, got {self!r}")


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
    # "dynamic": the DCM-previewed walk (``plan``); "static": the elastic, quasi-static step (``plan_static``)
    support: str = "dynamic"
    static: StaticSwing = StaticSwing()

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
        if self.support not in ("dynamic", "static"):
            raise ValueError(f"gait.support must be 'dynamic' or 'static', got {self.support!r}")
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
    # Quasi-static steps (``PatternGenerator.plan_static``): the tick where a caller moving the swing leg's hip, knee
    # and ankle may hold the schedule, the tick it then resumes from, and the pose (J,) its movers end in.
    hold: int | None = None
    resume: int | None = None
    swing_goal: np.ndarray | None = None
    # (N, J) d(reference)/d(height of the leg's own ankle), deg/m, each leg's columns for its own foot (quasi-static
    # steps: the double support's foot force control raises or presses each foot through it); None: not planned
    jac_foot_up: np.ndarray | None = None

    @property
    def stance_leg(self) -> str | None:
        """The leg that carries the body, None when standing."""
        return None if self.swing_leg is None else other_leg(self.swing_leg)

    @property
    def n(self) -> int:
        """Number of ticks."""
        return len(self.stage)


def level_ankle(ref: np.ndarray, hip_deg, knee_deg, hip: int, knee: int, ankle: int):
    """The ankle pitch (deg) that keeps the sole tilted as in the pose ``ref`` when hip and knee pitch move to
    ``hip_deg`` and ``knee_deg``: the sole's tilt is +-(hip - knee + ankle) + a constant (``body.FOOT_MOUNT_DEG``).
    ``hip``, ``knee`` and ``ankle`` are the joints' columns in ``ref``."""
    return ref[ankle] + (knee_deg - ref[knee]) - (hip_deg - ref[hip])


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

        wb = self._whole_body(com, pelvis_yaw, ankle, foot_yaw, lean0, jacobians)
        stage = _stages(n, lift, land, swing is not None)
        return StepPlan(swing, wb["joints"], wb["jac_fwd"], wb["jac_lat"], stage, zmp, com, dcm, wb["pelvis"],
                        wb["tilt_rate"], wb["midline"], wb["pelvis_lateral"], wb["com_lateral"], lift, land, feet_end)

    def _whole_body(self, com: np.ndarray, pelvis_yaw: np.ndarray, ankle: dict, foot_yaw: dict, lean0: float,
                    jacobians: bool) -> dict:
        """The pelvis that carries the planned CoM over the ankles, its joint references and (``jacobians``) their
        pelvis-shift Jacobians."""
        cfg, n = self.config, len(com)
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
        return dict(joints=joints, jac_fwd=jac_fwd, jac_lat=jac_lat, pelvis=pelvis, tilt=tilt, pitch=pitch,
                    tilt_rate=np.gradient(tilt, self.dt) if n > 1 else np.zeros(n),
                    midline=np.column_stack([mid_x, mid_y]), pelvis_lateral=com_lateral if self.sway else lateral,
                    com_lateral=com_lateral)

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

    # --- the elastic, quasi-static step ----------------------------------------------------------------------
    def plan_static(self, feet: dict, step: tuple[str, Foot] | None, com0: np.ndarray,
                    stand_ticks: int = 0, jacobians: bool = True) -> StepPlan:
        """Plan a quasi-static step (or, with ``step`` None, a stand of ``stand_ticks`` after the weight shift).

        Double support first: the CoM moves from ``com0`` at rest to rest over the stance sole (the midpoint of the
        soles for a stand) on a minimum-jerk path of ``static.shift_s``. Then the body holds still while the swing
        leg moves joint by joint (``_static_swing``): the pattern lifts the foot, swings the hip, extends the knee,
        sets the ankle and lowers the foot. ``hold`` is the tick where a caller who moves the swing leg's hip, knee
        and ankle itself may hold the schedule for as long as it takes (the body is statically balanced there);
        ``resume`` the tick it then goes on from (the lowering), skipping the pattern's own swing.
        """
        st = self.config.static
        n_shift = max(1, int(round(st.shift_s / self.dt)))
        swing, landing = step if step is not None else (None, None)
        target = self._static_com(feet, swing)
        phases = [max(1, int(round(x / self.dt))) for x in st.phases_s] if swing is not None else []
        n = n_shift + (sum(phases) + st.settle_ticks if swing is not None else max(1, int(stand_ticks)))
        tau = smooth(np.arange(1, n + 1) / n_shift)[:, None]
        com = np.asarray(com0, dtype=float) + (target - np.asarray(com0, dtype=float)) * tau
        feet_end = dict(feet) if swing is None else {**feet, swing: landing}
        yaw0, yaw1 = mean_yaw(feet), mean_yaw(feet_end)  # the pelvis turns in double support, then holds
        pelvis_yaw = yaw0 + wrap_angle(yaw1 - yaw0) * tau[:, 0]
        ankle = {leg: np.tile([f.x, f.y, body.FOOT_HEIGHT], (n, 1)) for leg, f in feet.items()}
        foot_yaw = {leg: np.full(n, f.yaw) for leg, f in feet.items()}
        wb = self._whole_body(com, pelvis_yaw, ankle, foot_yaw, 0.0, jacobians)
        joints = wb["joints"]
        eps = 0.005  # m
        raised = {leg: a + np.array([0.0, 0.0, eps]) for leg, a in ankle.items()}
        jac_up = (self._references(wb["pelvis"], wb["tilt"], wb["pitch"], raised, foot_yaw) - joints) / eps
        acc = np.gradient(np.gradient(com, self.dt, axis=0), self.dt, axis=0)
        zmp = com - acc / self.config.omega**2
        stage = np.where(np.arange(n) < n_shift // 2, 1, 2).astype(np.int8)
        lift = land = hold = resume = n_shift
        goal = None
        if swing is not None:
            lift, hold, resume, land, goal = self._static_swing(joints, wb, swing, feet, landing, n_shift, phases)
            per_leg = len(self.joints) // 2
            cols = slice(body.LEGS.index(swing) * per_leg, (body.LEGS.index(swing) + 1) * per_leg)
            if jacobians:  # the swing leg is in joint space
                wb["jac_fwd"][lift:, cols] = wb["jac_lat"][lift:, cols] = 0.0
            stage[lift:] = 3
            stage[resume:] = 4
            stage[land:] = 5
        return StepPlan(swing, joints, wb["jac_fwd"], wb["jac_lat"], stage, zmp, com,
                        com + np.gradient(com, self.dt, axis=0) / self.config.omega, wb["pelvis"], wb["tilt_rate"],
                        wb["midline"], wb["pelvis_lateral"], wb["com_lateral"], lift, land, feet_end,
                        hold=hold if swing is not None else None, resume=resume if swing is not None else None,
                        swing_goal=goal, jac_foot_up=jac_up)

    def swing_ankle(self, swing: str, goal: np.ndarray, hip_deg, knee_deg):
        """The swing ankle's pitch (deg) through the hip's and knee's part of a quasi-static swing: the sole tilted
        ``static.toe_up_deg`` toes-up from the level sole of ``goal`` (a pose, J), within the ankle's range."""
        hip, knee, ank = (self.joints.index(f"{swing}_{d}") for d in ("hip_pitch", "knee_pitch", "ankle_pitch"))
        tilt = body.leg_sign(swing) * self.config.static.toe_up_deg
        value = level_ankle(goal, hip_deg, knee_deg, hip, knee, ank) + tilt
        return np.clip(value, self._lower[ank], self._upper[ank])

    def _static_com(self, feet: dict, swing: str | None) -> np.ndarray:
        """Where the CoM rests: over the stance sole, ``static.com_inset_m`` toward the other foot (a stand: the
        midpoint of the soles)."""
        if swing is None:
            return (feet["left"].sole() + feet["right"].sole()) / 2
        stance, other = feet[other_leg(swing)].sole(), feet[swing].sole()
        yaw = feet[other_leg(swing)].yaw
        normal = np.array([-math.sin(yaw), math.cos(yaw)])
        toward = 1.0 if float(np.dot(other - stance, normal)) > 0 else -1.0
        return stance + toward * self.config.static.com_inset_m * normal

    def _static_swing(self, joints: np.ndarray, wb: dict, swing: str, feet: dict, landing: Foot, lift: int,
                      phases: list[int]) -> tuple[int, int, int, int, np.ndarray]:
        """Write the swing leg's references into ``joints`` from ``lift`` on (in place): the phases lift, hip,
        knee, ankle, lower (``static.phases_s``), in joint space between poses from the IK; return the ticks
        lift, hold, resume, land and the pose before lowering (the swing's goal: hip, knee and ankle there)."""
        st = self.config.static
        per_leg = len(self.joints) // 2
        cols = slice(body.LEGS.index(swing) * per_leg, (body.LEGS.index(swing) + 1) * per_leg)
        hip, knee, ank = (self.joints.index(f"{swing}_{d}") for d in ("hip_pitch", "knee_pitch", "ankle_pitch"))
        sign = body.leg_sign(swing)
        k = lift
        rows = np.repeat(wb["pelvis"][k:k + 1], 3, axis=0)
        tilt, pitch = np.repeat(wb["tilt"][k], 3), np.repeat(wb["pitch"][k], 3)
        stance = other_leg(swing)
        s0 = feet[swing]
        pos = np.array([[s0.x, s0.y, body.FOOT_HEIGHT], [landing.x, landing.y, body.FOOT_HEIGHT],
                        [landing.x, landing.y, body.FOOT_HEIGHT + st.prelanding_m]])
        ankle = {swing: pos, stance: np.repeat([[feet[stance].x, feet[stance].y, body.FOOT_HEIGHT]], 3, axis=0)}
        yaw = {swing: np.array([s0.yaw, landing.yaw, landing.yaw]), stance: np.full(3, feet[stance].yaw)}
        p0, p5, pre = self._references(rows, tilt, pitch, ankle, yaw)
        p1 = pre.copy()  # hip yaw and roll, ankle roll: already as they land
        p1[hip] = p0[hip] + sign * st.hip_lift_deg
        p1[knee] = p0[knee] + sign * st.knee_lift_deg
        p1[cols] = np.clip(p1[cols], self._lower[cols], self._upper[cols])
        p1[ank] = self.swing_ankle(swing, pre, p1[hip], p1[knee])
        n_a, n_hip, n_knee, n_ankle, n_low = phases
        seg = lambda a, b, m: a + (b - a) * smooth(np.arange(1, m + 1) / m)[:, None]  # noqa: E731
        after_hip, after_knee, goal = p1.copy(), p1.copy(), p1.copy()
        after_hip[hip] = after_knee[hip] = goal[hip] = pre[hip]
        after_knee[knee] = goal[knee] = pre[knee]
        goal[ank] = pre[ank]
        hip_seg, knee_seg = seg(p1, after_hip, n_hip), seg(after_hip, after_knee, n_knee)
        for part in (hip_seg, knee_seg):  # the ankle keeps the sole's swing tilt while hip and knee move
            part[:, ank] = self.swing_ankle(swing, pre, part[:, hip], part[:, knee])
        after_knee[ank] = knee_seg[-1, ank]
        path = [seg(p0[cols], p1[cols], n_a), hip_seg[:, cols], knee_seg[:, cols],
                seg(after_knee[cols], goal[cols], n_ankle), seg(goal[cols], p5[cols], n_low)]
        path = np.concatenate(path)
        land = lift + len(path)
        joints[lift:land, cols] = path
        joints[land:, cols] = p5[cols]
        return lift, lift + n_a, land - n_low, land, goal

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
