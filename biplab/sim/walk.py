"""Scripted walk (no learning) toward the target object: ``python -m biplab.sim.walk --strides N --seed S``.

Each time the robot has stopped in front of the target, the target moves to a new random place 2-4 m away within
+-45 deg of the robot's heading and the walk goes on (the paper's dynamic environment). With ``--json`` the
command prints one JSON object of the measurements; otherwise a short table.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np

import biplab.sim as sim
from biplab import cli
from biplab.sim import controllers, gait_toeout, walk_to_object, walker as walker_mod, zmp

REACH_M = walk_to_object.TARGET_REACHED_M


class RawStepRate:
    """Times raw ``mujoco.mj_step`` on a copy of the model in short bursts interleaved with the walk.

    Measuring side by side, under the same machine load as the environment steps, keeps the ratio of the two rates
    meaningful on a shared, noisy machine.
    """

    def __init__(self, physics) -> None:
        import mujoco

        self._mujoco = mujoco
        self._model = physics.model.ptr
        self._data = mujoco.MjData(self._model)
        self.steps = 0
        self.seconds = 0.0

    def burst(self, physics, n: int = 400) -> None:
        """Copy the current state and time ``n`` raw steps from it."""
        mj = self._mujoco
        self._data.qpos[:] = physics.data.qpos
        self._data.qvel[:] = physics.data.qvel
        self._data.ctrl[:] = physics.data.ctrl
        self._data.mocap_pos[:] = physics.data.mocap_pos
        mj.mj_forward(self._model, self._data)
        t0 = time.perf_counter()
        mj.mj_step(self._model, self._data, n)
        self.seconds += time.perf_counter() - t0
        self.steps += n

    @property
    def rate(self) -> float:
        """Raw steps per second over all bursts."""
        return self.steps / self.seconds if self.seconds else float("nan")


class TargetWatcher:
    """Decides when the robot has stopped in front of the target, and then moves the target on.

    "Stopped in front" means the walker has stood for ``settle_s`` within ``REACH_M + 0.3`` m of the target's
    centre; the stop counts as reaching the target when within ``REACH_M``. The target then moves 2-4 m away
    within +-45 deg of the robot's heading (the paper's dynamic environment), and ``on_move`` runs (a goal
    estimator forgets the old position there).
    """

    def __init__(self, env, on_move=None, settle_s: float = 0.5) -> None:
        self.env, self.on_move, self.settle_s = env, on_move, settle_s
        self.dt = env.control_timestep()
        self.stop_distances: list[float] = []
        self.reached = 0
        self._standing_ticks = 0

    def update(self, walker) -> None:
        """Call once per control tick, after ``env.step``."""
        physics = self.env.physics
        self._standing_ticks = self._standing_ticks + 1 if walker.standing else 0
        if self._standing_ticks * self.dt < self.settle_s:
            return
        dist = physics.distance_to_target()
        if dist <= REACH_M + 0.3:
            self.stop_distances.append(dist)
            self.reached += dist <= REACH_M
            self.env.task.move_target(physics, physics.torso_yaw(), tuple(physics.torso_position()[:2]))
            if self.on_move is not None:
                self.on_move()
            self._standing_ticks = 0


def default_config(variant: str):
    """Return the walking configuration a body variant walks with by default: the 10-DOF body the quasi-static
    toe-out gait (``gait_toeout``), the 12-DOF body the ZMP pattern generator with the online controllers."""
    return gait_toeout.ToeOutWalkerConfig() if variant == "10dof" else walker_mod.WalkerConfig()


def make_walker(config, dt: float, variant: str):
    """Return the walker for a configuration: the toe-out walker or the pattern-generator walker."""
    if isinstance(config, gait_toeout.ToeOutWalkerConfig):
        return gait_toeout.ToeOutWalker(config, dt, variant)
    return walker_mod.Walker(config, dt, variant)


def run(strides: int, seed: int, config: walker_mod.WalkerConfig | None = None, goal_fn=None,
        max_sim_s: float | None = None, variant: str = walker_mod.DEFAULT_VARIANT, design=None) -> dict:
    """Walk ``strides`` strides toward the (moving) target and return the measurements.

    ``goal_fn(physics, walker) -> xy or None`` supplies the goal; by default the target's true position.
    ``design`` (a ``body.Design``) replaces the body's default choices (the body study varies them).
    """
    if isinstance(strides, bool) or not isinstance(strides, int) or strides <= 0:
        raise ValueError(f"strides must be a positive integer, got {strides!r}")
    config = config or default_config(variant)
    env = sim.load(seed=seed, variant=variant, design=design)
    env.reset()
    physics = env.physics
    dt = env.control_timestep()
    n_sub = int(round(dt / physics.model.opt.timestep))
    walker = make_walker(config, dt, variant)
    walker.reset(physics)
    goal_fn = goal_fn or (lambda p, w: p.object_positions()[p.target_label()][:2])
    max_sim_s = max_sim_s or strides * 2 * config.gait.step_period_s * 4 + 20.0

    watcher = TargetWatcher(env, on_move=getattr(goal_fn, "reset", None))
    falls = touches = ticks = inside = 0
    pitch_sum = roll_sum = walked = 0.0
    prev_xy = physics.torso_position()[:2]
    prev_vel = physics.center_of_mass_velocity()
    touching = False
    t0 = time.perf_counter()
    physics_steps = 0
    loop_s = 0.0  # wall time inside the walker and env.step only: the measurements below are not counted
    raw = RawStepRate(physics)
    last_step = -1
    while walker.steps_taken < 2 * strides and physics.data.time < max_sim_s:
        walker.goal = goal_fn(physics, walker)
        t_tick = time.perf_counter()
        ts = env.step(walker(physics))
        loop_s += time.perf_counter() - t_tick
        physics_steps += n_sub
        ticks += 1
        if walker.steps_taken != last_step:  # once per step: a raw-rate burst under the same load
            last_step = walker.steps_taken
            raw.burst(physics)
        # Measurements: cart-table ZMP of eq. (3) against the support polygon, attitude, path, touches.
        vel = physics.center_of_mass_velocity()
        com = physics.center_of_mass()
        p_zmp = zmp.cart_table_zmp(com, (vel - prev_vel) / dt)
        prev_vel = vel
        hull = physics.support_polygon()
        inside += zmp.signed_margin(p_zmp, hull) >= 0.0 if len(hull) >= 3 else 0
        pitch, roll = physics.torso_pitch_roll()
        pitch_sum += abs(pitch)
        roll_sum += abs(roll)
        xy = physics.torso_position()[:2]
        walked += float(np.hypot(*(xy - prev_xy)))
        prev_xy = xy
        now_touching = physics.touching(physics.target_label())
        touches += now_touching and not touching
        touching = now_touching
        if ts.last():  # a fall: count it, start again from the start pose, keep walking
            falls += 1
            env.reset()
            walker.reset(physics)
            if hasattr(goal_fn, "reset"):
                goal_fn.reset()  # the arena was laid anew: a goal estimator must look again
            prev_xy, prev_vel = physics.torso_position()[:2], physics.center_of_mass_velocity()
            continue
        watcher.update(walker)
    wall = time.perf_counter() - t0
    return {
        "variant": variant,
        "controllers": list(config.controllers.enabled()),
        "strides": walker.steps_taken // 2,
        "falls": falls,
        "targets_reached": watcher.reached,
        "stop_distance_max_m": max(watcher.stop_distances) if watcher.stop_distances else None,
        "target_touches": touches,
        "distance_walked_m": walked,
        "zmp_inside_ratio": inside / max(ticks, 1),
        "mean_abs_pitch_deg": math.degrees(pitch_sum / max(ticks, 1)),
        "mean_abs_roll_deg": math.degrees(roll_sum / max(ticks, 1)),
        "wall_s": wall,
        "physics_steps_per_s": physics_steps / loop_s,
        "raw_mj_steps_per_s": raw.rate,
    }


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors)."""
    parser = cli.ArgumentParser(prog="python -m biplab.sim.walk", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, default=20, help="strides to walk (two steps each)")
    parser.add_argument("--seed", type=int, default=0, help="root seed of the arena and the target placements")
    parser.add_argument("--variant", default=walker_mod.DEFAULT_VARIANT, choices=sim.body.VARIANTS,
                        help="body: 12dof (default; ankle rolls, the ZMP pattern generator) or 10dof (the paper's "
                             "body, walking the slow quasi-static toe-out gait of biplab.sim.gait_toeout; see README "
                             "and python -m biplab.sim.study)")
    parser.add_argument("--controllers", default=None, metavar="NAMES",
                        help="comma-separated online controllers to switch on (default: the config's defaults; "
                             f"'none' for none); names: {', '.join(controllers.CONTROLLER_NAMES)}")
    parser.add_argument("--vision", action="store_true",
                        help="heading and stopping distance from the torso camera (biplab.vision.locate at 5 Hz) "
                             "instead of ground truth")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    try:
        config = None  # the variant's default gait
        if args.controllers is not None:
            names = [] if args.controllers.strip() == "none" else [n.strip() for n in args.controllers.split(",")]
            config = dataclasses.replace(walker_mod.WalkerConfig(), controllers=controllers.ControllerConfig.only(*names))
        goal_fn = None
        if args.vision:  # the command line composes sim with vision; the sim library never imports vision
            from biplab.experiment.vision_goal import VisionGoal

            goal_fn = VisionGoal()
        result = run(args.strides, args.seed, config=config, variant=args.variant, goal_fn=goal_fn)
        if goal_fn is not None:
            result["vision_frames"] = goal_fn.frames
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return cli.USAGE_ERROR
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
