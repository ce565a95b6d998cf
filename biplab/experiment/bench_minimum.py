"""The fewest iterations the rate limit really allows: replay sessions with a policy that always takes the largest
increment toward the goal, and compare with the learnt execution.

``python -m biplab.experiment.bench_minimum [--strides N] [--seed S]`` runs one session of N strides twice with the
default config: once as the experiment does (learn, then execute from the lookup table), once with every agent's
choice replaced by the largest increment toward its goal (the "oracle"). It prints, per joint, the execution
median, the oracle median and their ratio. The oracle is the honest floor: the servos do not move the whole
increment in one 10 ms tick, so ceil(|goal - start| / max_step) is not reachable.
"""

from __future__ import annotations

import sys

import numpy as np

from biplab import cli
from biplab.experiment import loop
from biplab.experiment.config import ExperimentConfig
from biplab.record import MemorySink
from biplab.rl import JointAgent
from biplab.rl.agent import Decision
from biplab.rl.core import state_of, toward_goal_action


def _oracle_act(self: JointAgent, current_deg: float) -> Decision:
    """Replacement for JointAgent.act: the largest increment toward the goal, no table read, no draw."""
    ep = self._require_episode()
    state = state_of(self.config, current_deg)
    action = toward_goal_action(self.increments, ep.goal_deg, current_deg)
    ep.iterations += 1
    ep.pending_state, ep.pending_action = state, action
    return Decision(state, action, float(self.increments[action]), float("nan"), False, "forced",
                    tuple(float(v) for v in self._q[state]))


def medians(n_strides: int, seed: int, oracle: bool) -> dict[str, float]:
    """Run one session; return the execution-phase median iterations per joint."""
    original = JointAgent.act
    if oracle:
        JointAgent.act = _oracle_act
    try:
        sink = MemorySink()
        loop.run(ExperimentConfig(strides=(n_strides,), seed=seed), sink, "bench")
    finally:
        JointAgent.act = original
    ep = sink.frame("episodes")
    ex = ep[(ep.phase == "execute") & ep.reached_goal & (ep.iterations > 0)]
    return {joint: float(np.median(ex[ex.joint == joint].iterations)) for joint in ("hip", "knee", "ankle")}


def main(argv=None) -> int:
    """Command-line entry point."""
    parser = cli.ArgumentParser(prog="python -m biplab.experiment.bench_minimum", description=__doc__.splitlines()[0])
    parser.add_argument("--strides", type=cli.positive_int, default=25)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    learnt, floor = medians(args.strides, args.seed, False), medians(args.strides, args.seed, True)
    result = {}
    for joint in learnt:
        result[f"{joint}_execute_median"] = learnt[joint]
        result[f"{joint}_oracle_median"] = floor[joint]
        result[f"{joint}_ratio"] = learnt[joint] / floor[joint]
    cli.print_result(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
