"""The 10-DOF body study: ``python -m biplab.sim.study [--strides N] [--seeds S ...] [--only TEXT] [--json]``.

Reruns every configuration tried to make the paper's 10-DOF body (no ankle roll) walk: the body's open choices
(``body.Design``: hip spacing, masses, link radii, sole stiffness), the lateral strategy and the gait parameters
(``gait.GaitConfig``), and the online controllers (``controllers.ControllerConfig``), each walked with
``biplab.sim.walk.run`` (ground-truth goal) for a few strides on a few seeds, beside the 12-DOF reference. Each
configuration reports its falls and its cart-table ZMP-inside ratio per seed. See README, "Two bodies".

Beside them, the quasi-static toe-out gait (``biplab.sim.gait_toeout``) as scripted trials on the raw model: from
the paper's start pose (both feet pivot out first) or from its toed-out double-support stance, ``2 x --strides``
straight steps at rest-to-rest speed (no targets, no turning: ``ToeOutWalker`` steers it on the walk command), each
seed perturbing the start pose and the landings; with its ablations (no sag compensation, at the default and at
stiffer servo gains) and parameter variants; and, planned on the kinematic model, which joints carry that gait's swing
(``toe_out_swing_travel``: on it the stance leg moves the swing foot, not the swing leg's own pitch joints).
"""

from __future__ import annotations

import dataclasses
import itertools

import sys
import time

import numpy as np

from biplab import cli
from biplab.sim import body, controllers, gait, gait_toeout, walk, walker

# Bodies tried. "paper_masses" is the default body (the 12-DOF walker is tuned on it); the others move mass into the
# torso (battery, computer, camera) and narrow the hips so that the stance hip roll's torso lean carries the CoM
# further (CoM shift per radian of lean about the stance hip: -0.013 m paper_masses, +0.046 m torso16, +0.074 m
# torso18, straight legs).
_LIGHT_LEGS = {"thigh_radius_m": 0.04, "shank_radius_m": 0.035}
BODIES = {
    "paper_masses": {},
    "torso16_hip50": dict(_LIGHT_LEGS, hip_offset_m=0.05, torso_kg=16.0, thigh_kg=2.0, shank_kg=1.5, foot_kg=0.8),
    "torso18_hip50": dict(_LIGHT_LEGS, hip_offset_m=0.05, torso_kg=18.0, thigh_kg=1.6, shank_kg=1.2, foot_kg=0.7),
    "torso18_hip60": dict(_LIGHT_LEGS, hip_offset_m=0.06, torso_kg=18.0, thigh_kg=1.6, shank_kg=1.2, foot_kg=0.7),
    # Hips as close as the soles allow (inner edges 1 mm from the mid-plane) on thin links, both mass layouts.
    "paper_masses_hip46_thin": dict(hip_offset_m=0.046, thigh_radius_m=0.03, shank_radius_m=0.028),
    "torso18_hip46_thin": dict(hip_offset_m=0.046, thigh_radius_m=0.03, shank_radius_m=0.028, torso_kg=18.0,
                               thigh_kg=1.6, shank_kg=1.2, foot_kg=0.7),
    "torso18_hip50_soft_soles": dict(_LIGHT_LEGS, hip_offset_m=0.05, torso_kg=18.0, thigh_kg=1.6, shank_kg=1.2,
                                     foot_kg=0.7, sole_timeconst_s=0.02),
}
# The torso-heavy bodies' CoM sits higher and less far ahead of the hips (measured at the start pose: 0.0155 m ahead
# and 0.854 m up, against 0.027 m and 0.721 m for paper_masses); their gaits use these.
_HEAVY_TORSO_GAIT = {"com_forward_of_pelvis_m": 0.02, "com_height_m": 0.76}
# The pelvis-shift planner (both bodies' default), spelled out.
SHIFT = dict(gait.LATERAL_DEFAULTS["shift"], lateral="shift")
NO_CONTROLLERS = {name: False for name in controllers.CONTROLLER_NAMES}


@dataclasses.dataclass(frozen=True)
class Configuration:
    """One configuration of the study: a body variant, its open body choices, gait and controllers."""

    name: str
    variant: str = "10dof"
    body: str = "paper_masses"
    gait: tuple = ()  # (field, value) pairs of gait.GaitConfig
    controllers: tuple = ()  # (field, value) pairs of controllers.ControllerConfig

    def walker_config(self) -> walker.WalkerConfig:
        """Return the walker configuration of this entry."""
        return walker.WalkerConfig(gait=gait.GaitConfig(**dict(self.gait)),
                                   controllers=controllers.ControllerConfig(**dict(self.controllers)))

    def design(self) -> body.Design:
        """Return the body design of this entry."""
        return body.Design(**BODIES[self.body])


def _items(**kwargs) -> tuple:
    return tuple(sorted(kwargs.items()))


def configurations() -> list[Configuration]:
    """Return every configuration tried, in the order they are run."""
    out = [
        Configuration("12dof_reference", variant="12dof"),
        Configuration("10dof_shift_planner", gait=_items(**SHIFT)),
        Configuration("10dof_shift_planner_no_controllers", gait=_items(**SHIFT), controllers=_items(**NO_CONTROLLERS)),
        Configuration("10dof_sway_defaults", gait=_items(lateral="sway")),
    ]
    # The sway gait over bodies, step period, assumed CoM shift per radian of lean, ZMP inset and double support;
    # the hips-together bodies with the insets that put the planned ZMP near their soles' inner edges.
    wide = itertools.product(("paper_masses", "torso16_hip50", "torso18_hip50", "torso18_hip60"), (0.4, 0.6, 0.8),
                             (0.05, 0.08, 0.12), (0.015, 0.03), (0.1, 0.3))
    narrow = itertools.product(("paper_masses_hip46_thin", "torso18_hip46_thin"), (0.4, 0.6), (0.05, 0.1),
                               (0.03, 0.04), (0.1, 0.3))
    for name, period, lever, inset, ds in itertools.chain(wide, narrow):
        g = dict(step_period_s=period, stride_length_m=round(0.3 * period / 0.8, 3), torso_lever_m=lever,
                 zmp_inset_m=inset, double_support_ratio=ds, lateral="sway")
        if name.startswith("torso"):
            g.update(_HEAVY_TORSO_GAIT)
        out.append(Configuration(f"sway_{name}_T{period}_lever{lever}_inset{inset}_ds{ds}", body=name,
                                 gait=_items(**g)))
    # Controller ablations on one torso-heavy sway gait: none, the defaults, the lateral DCM hip strategy (both
    # signs), capture-point foot placement, both; and the same with soft soles.
    base = dict(_HEAVY_TORSO_GAIT, step_period_s=0.6, stride_length_m=0.2, torso_lever_m=0.07, zmp_inset_m=0.03,
                double_support_ratio=0.3, lateral="sway")
    ablations = {
        "none": NO_CONTROLLERS,
        "defaults": {},
        "lateral_dcm_minus300": {"lateral_dcm": True, "lateral_dcm_deg_per_m": -300.0},
        "lateral_dcm_plus300": {"lateral_dcm": True, "lateral_dcm_deg_per_m": 300.0},
        "foot_placement150": {"foot_placement": True, "foot_placement_deg_per_m": 150.0},
        "lateral_dcm_minus300_foot_placement150": {"lateral_dcm": True, "lateral_dcm_deg_per_m": -300.0,
                                                   "foot_placement": True, "foot_placement_deg_per_m": 150.0},
    }
    for body_name in ("torso18_hip50", "torso18_hip50_soft_soles"):
        for label, ctl in ablations.items():
            out.append(Configuration(f"controllers_{label}_{body_name}", body=body_name, gait=_items(**base),
                                     controllers=_items(**ctl)))
    # The lean continued from the measured one at each plan's start (no stance hip roll jump), same ablations.
    for label, ctl in ablations.items():
        out.append(Configuration(f"measured_lean_{label}_torso18_hip50", body="torso18_hip50",
                                 gait=_items(**base, sway_from_measured_lean=True), controllers=_items(**ctl)))
    return out


@dataclasses.dataclass(frozen=True)
class ToeOutTrial:
    """One configuration of the toe-out gait's scripted trial (``gait_toeout.walk_trial``)."""

    name: str
    gait: tuple = ()  # (field, value) pairs of gait_toeout.ToeOutGait
    gain_scale: float = 1.0  # every servo's kp, kv and torque limit scaled (a diagnostic: the body's are 1)
    from_start_pose: bool = False  # start in the paper's start pose (the feet pivot out first), else in the stance


def toe_out_trials() -> list[ToeOutTrial]:
    """Return every toe-out trial configuration tried, in the order they are run."""
    return [
        ToeOutTrial("toeout_from_start_pose", from_start_pose=True),
        ToeOutTrial("toeout_from_start_pose_no_sag_compensation", gait=_items(compensate=False), from_start_pose=True),
        ToeOutTrial("toeout_default"),
        ToeOutTrial("toeout_no_sag_compensation", gait=_items(compensate=False)),
        ToeOutTrial("toeout_no_sag_compensation_gains_x2", gait=_items(compensate=False), gain_scale=2.0),
        ToeOutTrial("toeout_no_sag_compensation_gains_x4", gait=_items(compensate=False), gain_scale=4.0),
        ToeOutTrial("toeout_toe_out30", gait=_items(toe_out_deg=30.0)),
        ToeOutTrial("toeout_lean_back10", gait=_items(pitch_deg=-10.0)),
        ToeOutTrial("toeout_lean_back20", gait=_items(pitch_deg=-20.0)),
        ToeOutTrial("toeout_width0.14", gait=_items(width_m=0.14)),
        ToeOutTrial("toeout_swing2s", gait=_items(swing_s=2.0)),
    ]


def run_toe_out_trial(config: ToeOutTrial, strides: int, seeds: list[int]) -> dict:
    """Run one toe-out trial configuration on every seed (two steps a stride) and return its falls and ZMP ratios."""
    gait_config = gait_toeout.ToeOutGait(**dict(config.gait))
    runs = [gait_toeout.walk_trial(2 * strides, seed, gait_config, gain_scale=config.gain_scale,
                                   from_start_pose=config.from_start_pose) for seed in seeds]
    inside = [r["zmp_inside_ratio"] for r in runs]
    return {
        "name": config.name,
        "variant": "10dof",
        "gait": dict(config.gait),
        "gain_scale": config.gain_scale,
        "from_start_pose": config.from_start_pose,
        "steps": [r["steps"] for r in runs],
        "falls": [r["falls"] for r in runs],
        "falls_total": sum(r["falls"] for r in runs),
        "zmp_inside_ratio": inside,
        "zmp_inside_min": min(inside),
        "distance_m": [round(r["distance_m"], 3) for r in runs],
    }


def double_support_margins() -> dict[str, float]:
    """Return how far inside the left sole (m) the CoM gets with both soles flat, per stance, on the default body.

    The start pose's parallel feet; the same toed out 13 deg about the sole centres (about the most before the heels
    touch); toed out 40 deg about the heels; toed out 45 deg about points 0.09 m behind the sole centres (what the
    toe-out gait's start does: both feet pivot, sliding, from the start pose); and the gait's walking stance (left
    foot 0.10 m ahead, toed out 40 deg, soles 0.16 m apart). A foot can lift quasi-statically only from a stance with
    a positive margin; each is a local optimum of the IK, so a lower bound.
    """
    from biplab.sim import walk_to_object

    planner = gait_toeout.ToeOutPlanner(walk_to_object.build_spec("10dof").compile(), gait_toeout.ToeOutGait())
    stances = {"start_pose": planner.start_stance(), "start_pose_toe_out13": planner.start_stance(13.0),
               "start_pose_heel_pivots40": planner.start_stance(40.0, 0.12),
               "start_pose_pivots45": planner.start_stance(planner.gait.pivot_deg, planner.gait.pivot_behind_m),
               "toe_out_walking_stance": planner.stance(0.0)}
    out = {name: planner.best_margin(feet, "left") for name, feet in stances.items()}
    # The soles' mount turned in 40 deg (body.Design.foot_mount_yaw_deg = -40; hip yaws +-40 keep the soles parallel
    # to the heading, so the legs' pitch axes are toed out while the feet stay side by side, 10 mm apart): the CoM
    # gets over the rear sole, not the front one, so a forward step cannot lift its rear foot.
    mounted = gait_toeout.ToeOutPlanner(
        walk_to_object.build_spec("10dof", body.Design(foot_mount_yaw_deg=-40.0)).compile(), gait_toeout.ToeOutGait())
    for name, ahead in (("mount_toe_in40_left_front0.06", 0.03), ("mount_toe_in40_left_rear0.06", -0.03)):
        feet = {"left": (np.array([ahead, 0.05, 0.0]), 0.0), "right": (np.array([-ahead, -0.05, 0.0]), 0.0)}
        out[name] = mounted.best_margin(feet, "left", hip_yaw_deg=(40.0, -40.0))
    return out


SWING_TRAVEL_STEPS_M = (0.10, 0.15, 0.20)  # the gait's step (0.10) and two longer ones


def toe_out_swing_travel(step_lengths: tuple = SWING_TRAVEL_STEPS_M, steps: int = 3) -> dict:
    """Return which joints carry the toe-out gait's swing: for each step length, the mean change (deg) of every
    joint of the swing leg and of the stance leg from lift-off to the end of the swing phase (the pose from which
    the foot is lowered), over ``steps`` straight steps planned on the default body from the gait's walking stance;
    the swing sole's horizontal travel over the same keys (m); and the planned CoM margin inside the stance sole at
    lift-off (mm; negative: the rear foot cannot lift quasi-statically).

    Kinematics only (the planner's whole-body IK; no physics): it asks whether a joint agent owning the swing leg's
    hip pitch, knee and ankle would move them on the paper's scale (hip -15 -> 15 deg) on this gait.
    """
    from biplab.sim import walk_to_object

    model = walk_to_object.build_spec("10dof").compile()
    out = {}
    for step_m in step_lengths:
        gait_config = gait_toeout.ToeOutGait(step_m=step_m)
        planner = gait_toeout.ToeOutPlanner(model, gait_config)
        names = [model.joint(j).name for j in planner.ik.hinges]
        keys_in = gait_config.keys
        lift = keys_in(gait_config.shift_s) + keys_in(gait_config.unload_s) + keys_in(gait_config.lift_s) - 1
        swing_end = lift + keys_in(gait_config.swing_s)
        feet = planner.stance(0.0)
        q, swing = planner.initial(feet), "right"
        rng = np.random.default_rng(0)
        change = {"swing": {}, "stance": {}}
        sole_travel, lift_margin = [], []
        for _ in range(steps):
            stance = "left" if swing == "right" else "right"
            keys, new_feet = planner.step(q, feet, swing,
                                          gait_toeout.straight_landing(gait_config, feet, swing, step_m, rng))
            delta = np.degrees(keys[swing_end][0][planner.ik.qadr] - keys[lift][0][planner.ik.qadr])
            for name, d in zip(names, delta):
                leg, joint = name.split("_", 1)
                change["swing" if leg == swing else "stance"].setdefault(joint, []).append(abs(float(d)))
            soles = []
            for k in (lift, swing_end):
                planner.ik.set(keys[k][0])
                soles.append(planner.ik.sole_pose(swing)[0][:2])
            sole_travel.append(float(np.linalg.norm(soles[1] - soles[0])))
            lift_margin.append(planner.margin_at_lift * 1000)
            q, feet, swing = keys[-1][0], new_feet, stance
        out[f"step_{step_m:.2f}_m"] = {
            "swing_leg_deg": {j: round(float(np.mean(v)), 1) for j, v in change["swing"].items()},
            "stance_leg_deg": {j: round(float(np.mean(v)), 1) for j, v in change["stance"].items()},
            "swing_sole_travel_m": round(float(np.mean(sole_travel)), 3),
            "margin_at_lift_mm": round(float(np.mean(lift_margin)), 1),
        }
    return out


def flat_sole_margin(design: body.Design) -> float:
    """Return how far the CoM lies inside (+) or outside (-) a flat stance sole's inner edge at the start pose (m).

    Simulator ground truth: the paper's start pose (both soles flat, pelvis level), the CoM's lateral distance to
    the left sole's inner edge. With both soles flat the pelvis cannot roll (Table 2's hip rolls only abduct), so
    single support begins from this CoM at rest; the stance hip roll can then only lean the torso toward the stance
    side, which accelerates the CoM toward the stance side and puts the cart-table ZMP (c - z c''/g) medial of the
    CoM: a negative margin means the ZMP starts single support outside the stance sole.
    """
    import biplab.sim as sim

    env = sim.load(seed=0, design=design)
    env.reset()
    physics = env.physics
    foot = physics.model.name2id("left_foot", "geom")
    rot = physics.data.geom_xmat[foot].reshape(3, 3)
    half_width = float(physics.model.geom_size[foot][1])
    inner_edge = physics.data.geom_xpos[foot] - rot[:, 1] * half_width  # the foot's -y side faces the mid-plane
    return float(physics.center_of_mass()[1] - inner_edge[1])


def run_configuration(config: Configuration, strides: int, seeds: list[int]) -> dict:
    """Walk one configuration on every seed and return its falls and ZMP-inside ratios."""
    runs = [walk.run(strides, seed, config=config.walker_config(), variant=config.variant, design=config.design())
            for seed in seeds]
    falls = [r["falls"] for r in runs]
    inside = [r["zmp_inside_ratio"] for r in runs]
    return {
        "name": config.name,
        "variant": config.variant,
        "body": dict(BODIES[config.body], name=config.body),
        "gait": dict(config.gait),
        "controllers": list(config.walker_config().controllers.enabled()),
        "controller_settings": dict(config.controllers),
        "falls": falls,
        "falls_total": sum(falls),
        "zmp_inside_ratio": inside,
        "zmp_inside_min": min(inside),
        "targets_reached": sum(r["targets_reached"] for r in runs),
    }


def _print_text(result: dict, strides: int, seeds: list[int]) -> None:
    """The study's result as lines of text (``--json`` prints it whole)."""
    rows, trial_rows = result["results"], result["toe_out_trial_results"]
    margins, ten = result["com_to_flat_sole_inner_edge_m"], [r for r in rows if r["variant"] == "10dof"]
    width = max(len(r["name"]) for r in [*rows, *trial_rows])
    for r in [*rows, *trial_rows]:
        ratios = " ".join(f"{x:.3f}" for x in r["zmp_inside_ratio"])
        print(f"{r['name']:<{width}}  falls {r['falls']}  zmp_inside {ratios}")
    for name, margin in margins.items():
        print(f"body {name}: the CoM lies {margin * 1000:+.1f} mm from a flat stance sole's inner edge at the "
              "start pose (negative: outside the sole)")
    if rows:
        print(f"{result['ten_dof_without_falls']} of {len(ten)} 10-DOF configurations walked {strides} "
              f"strides on seeds {seeds} without a fall; with ZMP inside >= 0.95 as well: "
              f"{result['ten_dof_without_falls_and_zmp_inside_0_95']}")
    for name, margin in result["double_support_com_margin_m"].items():
        print(f"stance {name}: with both soles flat the CoM gets {margin * 1000:+.1f} mm inside the left sole")
    for steps, travel in result["toe_out_swing_travel"].items():
        swing_leg, stance_leg = travel["swing_leg_deg"], travel["stance_leg_deg"]
        print(f"toe-out {steps}, lift-off to the end of the swing: swing leg hip pitch {swing_leg['hip_pitch']}, "
              f"knee {swing_leg['knee_pitch']}, ankle {swing_leg['ankle_pitch']} deg; stance leg hip pitch "
              f"{stance_leg['hip_pitch']}, knee {stance_leg['knee_pitch']}, ankle {stance_leg['ankle_pitch']} deg; "
              f"swing sole {travel['swing_sole_travel_m']} m; "
              f"CoM margin at lift-off {travel['margin_at_lift_mm']} mm")
    if trial_rows:
        print(f"toe-out trials ({2 * strides} straight steps, no targets): "
              f"{result['toe_out_trials_without_falls_and_zmp_inside_0_95']} of {len(trial_rows)} without a fall "
              "and with ZMP inside >= 0.95 on every seed")


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors)."""
    parser = cli.ArgumentParser(prog="python -m biplab.sim.study", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, default=5, help="strides per walk (default 5)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001],
                        help="seeds to walk each configuration on (default 1000 1001, the tuning seeds)")
    parser.add_argument("--only", default=None, metavar="TEXT",
                        help="run only the configurations whose name contains TEXT")
    parser.add_argument("--list", action="store_true", help="list the configurations' names and exit")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    chosen = [c for c in configurations() if args.only is None or args.only in c.name]
    trials = [c for c in toe_out_trials() if args.only is None or args.only in c.name]
    if not chosen and not trials:
        parser.error(f"--only {args.only!r} matches no configuration (see --list)")
    if args.list:
        print("\n".join(c.name for c in [*chosen, *trials]))
        return 0
    t0 = time.perf_counter()
    margins = {name: flat_sole_margin(body.Design(**BODIES[name])) for name in sorted({c.body for c in chosen})}
    rows = [run_configuration(c, args.strides, args.seeds) for c in chosen]
    trial_rows = [run_toe_out_trial(c, args.strides, args.seeds) for c in trials]
    ten = [r for r in rows if r["variant"] == "10dof"]
    best = min(ten, key=lambda r: (r["falls_total"], -r["zmp_inside_min"])) if ten else None
    result = {
        "strides": args.strides,
        "seeds": args.seeds,
        "configurations": len(rows),
        "ten_dof_without_falls": sum(r["falls_total"] == 0 for r in ten),
        "ten_dof_without_falls_and_zmp_inside_0_95": sum(r["falls_total"] == 0 and r["zmp_inside_min"] >= 0.95
                                                          for r in ten),
        "com_to_flat_sole_inner_edge_m": margins,
        "best_ten_dof": None if best is None else {k: best[k] for k in ("name", "falls", "zmp_inside_ratio")},
        "double_support_com_margin_m": double_support_margins() if trials else {},
        "toe_out_swing_travel": toe_out_swing_travel() if trials else {},
        "toe_out_trials": len(trial_rows),
        "toe_out_trials_without_falls_and_zmp_inside_0_95": sum(r["falls_total"] == 0 and r["zmp_inside_min"] >= 0.95
                                                                for r in trial_rows),
        "wall_s": time.perf_counter() - t0,
        "results": rows,
        "toe_out_trial_results": trial_rows,
    }
    if args.json:
        cli.print_result(result, True)
    else:
        _print_text(result, args.strides, args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
