"""Scripted walk (no learning) toward the target object: ``python -m biplab.sim.walk --strides N --seed S``.

The paper's 10-DOF body walks the quasi-static toe-out gait by default; ``--variant 12dof`` walks the body with ankle
rolls on the ZMP pattern generator (the one the experiment's agents drive).

Each time the robot has stopped in front of the target, the task moves the target to a new random place 2-4 m away
within +-45 deg of the robot's heading and the walk goes on (the paper's dynamic environment; the rule is
``walk_to_object.WalkToObject``'s). With ``--json`` the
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
from biplab.sim import controllers, gait_toeout, walker as walker_mod, zmp
from biplab.sim.steering import true_obstacles

# The body the walk commands walk by default: the paper's, on the quasi-static toe-out gait (``gait_toeout``);
# "12dof" (ankle rolls) walks the ZMP pattern generator with the online controllers (``walker``).
DEFAULT_VARIANT = "10dof"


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


class _Measures:
    """What the walk measures each tick: cart-table ZMP of eq. (3) against the support polygon, attitude, path and
    touches of the target."""

    def __init__(self, physics, dt: float) -> None:
        self.dt = dt
        self.ticks = self.inside = self.touches = 0
        self.pitch_sum = self.roll_sum = self.walked = 0.0
        self.touching = False
        self.restart(physics)

    def restart(self, physics) -> None:
        """After a reset: the path and the CoM velocity start again from the start pose."""
        self.prev_xy, self.prev_vel = physics.torso_position()[:2], physics.center_of_mass_velocity()

    def tick(self, physics) -> None:
        self.ticks += 1
        vel = physics.center_of_mass_velocity()
        com = physics.center_of_mass()
        p_zmp = zmp.cart_table_zmp(com, (vel - self.prev_vel) / self.dt)
        self.prev_vel = vel
        hull = physics.support_polygon()
        self.inside += zmp.inside(p_zmp, hull)
        pitch, roll = physics.torso_pitch_roll()
        self.pitch_sum += abs(pitch)
        self.roll_sum += abs(roll)
        xy = physics.torso_position()[:2]
        self.walked += float(np.hypot(*(xy - self.prev_xy)))
        self.prev_xy = xy
        now_touching = physics.touching(physics.target_label())
        self.touches += now_touching and not self.touching
        self.touching = now_touching

    def result(self) -> dict:
        n = max(self.ticks, 1)
        return {"target_touches": self.touches, "distance_walked_m": self.walked, "zmp_inside_ratio": self.inside / n,
                "mean_abs_pitch_deg": math.degrees(self.pitch_sum / n),
                "mean_abs_roll_deg": math.degrees(self.roll_sum / n)}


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
        max_sim_s: float | None = None, variant: str = DEFAULT_VARIANT, design=None,
        obstacles_fn=None, timestep_s: float | None = None) -> dict:
    """Walk ``strides`` strides toward the (moving) target and return the measurements.

    ``goal_fn(physics, walker) -> xy or None`` supplies the goal; by default the target's true position.
    ``obstacles_fn(physics, walker) -> [xy]`` supplies the objects a walker with ``obstacles`` (the toe-out walker)
    steers around; by default the other objects' true positions (``true_obstacles``).
    ``design`` (a ``body.Design``) replaces the body's default choices (the body study varies them);
    ``timestep_s`` replaces the model's 1 ms physics step (the experiment's is 2 ms:
    ``ExperimentConfig.physics_timestep_s``).
    """
    if isinstance(strides, bool) or not isinstance(strides, int) or strides <= 0:
        raise ValueError(f"strides must be a positive integer, got {strides!r}")
    config = config or default_config(variant)
    env = sim.load(seed=seed, variant=variant, design=design, timestep_s=timestep_s)
    env.reset()
    physics, task = env.physics, env.task  # the task judges the stops in front of the target and moves it on
    dt = env.control_timestep()
    n_sub = int(round(dt / physics.model.opt.timestep))
    walker = make_walker(config, dt, variant)
    walker.reset(physics)
    goal_fn = goal_fn or (lambda p, w: p.object_positions()[p.target_label()][:2])
    obstacles_fn = obstacles_fn or true_obstacles
    avoids = hasattr(walker, "obstacles")
    max_sim_s = max_sim_s or strides * 2 * config.gait.step_period_s * 4 + 20.0
    measures, raw = _Measures(physics, dt), RawStepRate(physics)
    falls = physics_steps = 0
    loop_s = 0.0  # wall time inside the walker and env.step only: the measurements are not counted
    last_step = -1
    t0 = time.perf_counter()
    while walker.steps_taken < 2 * strides and physics.data.time < max_sim_s:
        walker.goal = goal_fn(physics, walker)
        if avoids:
            walker.obstacles = obstacles_fn(physics, walker)
        t_tick = time.perf_counter()
        ref = walker(physics)
        task.report_standing(walker.standing)
        moves = len(task.stop_distances)
        ts = env.step(ref)
        loop_s += time.perf_counter() - t_tick
        physics_steps += n_sub
        if walker.steps_taken != last_step:  # once per step: a raw-rate burst under the same load
            last_step = walker.steps_taken
            raw.burst(physics)
        measures.tick(physics)
        if ts.last():  # a fall: count it, start again from the start pose, keep walking
            falls += 1
            env.reset()
            walker.reset(physics)
            measures.restart(physics)
        if (ts.last() or len(task.stop_distances) > moves) and hasattr(goal_fn, "reset"):
            goal_fn.reset()  # the arena was laid anew or the target moved: a goal estimator must look again
    return {"variant": variant, "controllers": list(config.controllers.enabled()),
            "strides": walker.steps_taken // 2, "falls": falls, "targets_reached": task.reached,
            "stop_distance_max_m": max(task.stop_distances) if task.stop_distances else None, **measures.result(),
            "wall_s": time.perf_counter() - t0, "physics_steps_per_s": physics_steps / loop_s,
            "raw_mj_steps_per_s": raw.rate}


def parser(prog: str = "python -m biplab.sim.walk", description: str = __doc__.splitlines()[0]):
    """The walk's command-line options (``biplab.experiment.vision_walk`` takes the same)."""
    p = cli.ArgumentParser(prog=prog, description=description)
    p.add_argument("--strides", type=cli.positive_int, default=20, help="strides to walk (two steps each)")
    p.add_argument("--seed", type=int, default=0, help="root seed of the arena and the target placements")
    p.add_argument("--variant", default=DEFAULT_VARIANT, choices=sim.body.VARIANTS,
                   help="body: 10dof (default; the paper's body, walking the slow quasi-static toe-out gait of "
                        "biplab.sim.gait_toeout; see README and python -m biplab.sim.study) or 12dof (ankle rolls, "
                        "the ZMP pattern generator with the online controllers)")
    p.add_argument("--controllers", default=None, metavar="NAMES",
                   help="12dof only: comma-separated online controllers to switch on (default: the config's "
                        f"defaults; 'none' for none); names: {', '.join(controllers.CONTROLLER_NAMES)}")
    p.add_argument("--timestep-ms", type=float, default=None, metavar="MS",
                   help="physics step in ms (default 1; python -m biplab.record's experiment runs 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def timestep_s(args) -> float | None:
    """The ``--timestep-ms`` option in seconds (None: the model's own)."""
    return None if args.timestep_ms is None else args.timestep_ms / 1000.0


def walker_config(controller_names: str | None, variant: str) -> walker_mod.WalkerConfig | None:
    """The pattern-generator walker's config with the ``--controllers`` selection; None (no selection): the variant's
    default gait (``default_config``). ValueError on a bad name, or on a selection for the 10-DOF body, whose
    toe-out gait has no online controllers (Table 3's act on the pattern generator's plans)."""
    if controller_names is None:
        return None
    if variant == "10dof":
        raise ValueError("--controllers: the 10-DOF body's toe-out gait has no online controllers (they act on the "
                         "pattern generator's plans); use --variant 12dof")
    config = walker_mod.WalkerConfig()
    names = [] if controller_names.strip() == "none" else [n.strip() for n in controller_names.split(",")]
    return dataclasses.replace(config, controllers=controllers.ControllerConfig.only(*names))


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors)."""
    p = parser()
    p.add_argument("--vision", action="store_true", help="moved: python -m biplab.experiment.vision_walk")
    args = p.parse_args(argv)
    if args.vision:  # the sim never imports vision: walking on vision is the composer's command
        p.error("--vision moved to python -m biplab.experiment.vision_walk (the same options)")
    try:
        result = run(args.strides, args.seed, config=walker_config(args.controllers, args.variant),
                     variant=args.variant, timestep_s=timestep_s(args))
    except ValueError as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return cli.USAGE_ERROR
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
