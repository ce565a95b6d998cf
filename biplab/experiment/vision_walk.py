"""The scripted walk on vision: ``python -m biplab.experiment.vision_walk --strides N --seed S [...]``.

The options and the measurements of ``python -m biplab.sim.walk``, with the goal from the torso camera
(``VisionGoal``: ``biplab.vision.locate`` at 5 Hz of simulated time) instead of ground truth, and the other
objects where vision last saw them (``VisionGoal.obstacles``) as what the toe-out walker steers around; the JSON
adds ``vision_frames``. It lives with the composer because it joins the simulator and vision, which never import each
other.
"""

from __future__ import annotations

import sys

from biplab import cli
from biplab.experiment.vision_goal import VisionGoal
from biplab.sim import walk

RATE_HZ = 5.0  # torso-camera frames per simulated second on this walk (the experiment renders at 2 Hz)
ROLL_GATE_DEG = 10.0  # on the 10-DOF body (its gait rolls the torso), frames rolled further only start an estimate
# ... and so does a box the image's border cuts (its top edge alone places it 0.07-0.09 m short: VisionGoal).


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit code (2 for usage and input errors)."""
    parser = walk.parser("python -m biplab.experiment.vision_walk", __doc__.splitlines()[0])
    args = parser.parse_args(argv)
    ten = args.variant == "10dof"
    goal_fn = VisionGoal(rate_hz=RATE_HZ, max_roll_deg=ROLL_GATE_DEG if ten else None, edge_gate=ten)
    try:
        result = walk.run(args.strides, args.seed, config=walk.walker_config(args.controllers, args.variant),
                          variant=args.variant, goal_fn=goal_fn, obstacles_fn=goal_fn.obstacles,
                          timestep_s=walk.timestep_s(args))
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return cli.USAGE_ERROR
    result["vision_frames"] = goal_fn.frames
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
