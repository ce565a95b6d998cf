"""The quasi-static step walked by the pattern generator alone: does the one-foot hold stand?

``python -m biplab.sim.hold_trial --steps 10 --seed S [--no-sag] [--no-balance] [--no-foot-force] [--phase-s T]
[--shift-s T] [--com-inset-m M] [--json]`` walks ``--steps`` steps of the elastic quasi-static gait
(``gait.GaitConfig(support="static")``) toward the task's target with ground truth on the 12-DOF body, the pattern
generator playing the whole swing (no agents), and prints the falls, the share of ticks whose cart-table ZMP lies
inside the support polygon and the simulated seconds. ``--no-sag``, ``--no-balance`` and ``--no-foot-force`` switch
off the walker's servo sag compensation, the stance ankle's CoM balance (with the swing sole's leveller) and the
double support's foot force control; ``--phase-s`` sets every phase of the swing (lift, hip, knee, ankle, lower;
seconds each). Each fall restarts the walk from the start pose; steps count on.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

from biplab import cli
from biplab.sim import gait, load, walker as walker_mod, zmp


def trial(steps: int, seed: int, sag: bool = True, balance: bool = True, phase_s: float | None = None,
          com_inset_m: float = 0.0, foot_force: bool = True, shift_s: float | None = None) -> dict:
    """Walk ``steps`` quasi-static steps; return falls, ZMP-inside ratio, simulated and wall seconds."""
    static = gait.StaticSwing(com_inset_m=com_inset_m)  # the default phases unless --phase-s
    if phase_s is not None:
        static = dataclasses.replace(static, phases_s=(phase_s,) * 5)
    if shift_s is not None:
        static = dataclasses.replace(static, shift_s=shift_s)
    config = walker_mod.WalkerConfig(gait=gait.GaitConfig(support="static", static=static), sag_compensation=sag,
                                     stance_balance=balance, foot_force=foot_force)
    env = load(seed=seed, variant="12dof")
    env.reset()
    physics = env.physics
    dt = env.control_timestep()
    walker = walker_mod.Walker(config, dt, "12dof")
    walker.reset(physics)
    falls = inside = ticks = 0
    sim_s, wall0, prev = 0.0, time.perf_counter(), physics.center_of_mass_velocity()
    while walker.steps_taken <= steps:  # until the step after the last begins
        walker.goal = physics.target_position()[:2]
        ref = walker(physics)
        env.task.report_standing(walker.standing)
        ts = env.step(ref)
        vel = physics.center_of_mass_velocity()
        p = zmp.cart_table_zmp(physics.center_of_mass(), (vel - prev) / dt)
        prev = vel
        hull = physics.support_polygon()
        ticks += 1
        inside += zmp.inside(p, hull)
        if ts.last():
            falls += 1
            sim_s += physics.data.time
            env.reset()
            walker.reset(physics)
            prev = physics.center_of_mass_velocity()
    return dict(steps=steps, seed=seed, falls=falls, zmp_inside_ratio=inside / max(ticks, 1),
                sim_s=sim_s + physics.data.time, wall_s=time.perf_counter() - wall0)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = cli.ArgumentParser(prog="python -m biplab.sim.hold_trial", description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=cli.positive_int, default=10)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--no-sag", action="store_true", help="no servo sag compensation")
    parser.add_argument("--no-balance", action="store_true", help="no stance ankle balance, no sole leveller")
    parser.add_argument("--no-foot-force", action="store_true", help="no foot force control in double support")
    parser.add_argument("--phase-s", type=float, default=None, help="seconds of each of the swing's five phases")
    parser.add_argument("--shift-s", type=float, default=None, help="seconds of the double support's weight shift")
    parser.add_argument("--com-inset-m", type=float, default=0.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    for name in ("phase_s", "shift_s"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            parser.error(f"--{name.replace('_', '-')} must be positive, got {value!r}")
    out = trial(args.steps, args.seed, not args.no_sag, not args.no_balance, args.phase_s, args.com_inset_m,
                not args.no_foot_force, args.shift_s)
    print(json.dumps(out) if args.json else " ".join(f"{k}={v}" for k, v in out.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
