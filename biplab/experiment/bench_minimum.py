"""The fewest iterations the actions really allow: replay sessions with a policy whose every action lands the
joint nearest its goal, and compare with the learnt execution.

``python -m biplab.experiment.bench_minimum [--strides N] [--seed S]`` runs one session of N strides twice with the
default config: once as the experiment does (learn, then execute from the lookup table), once with every agent's
choice replaced by the action that lands its joint nearest its goal (the "oracle"). It prints, per joint, the
execution median, the oracle median and their ratio. The oracle is the honest floor: the servos do not land the
joint exactly on its target, so ceil(|goal - start| / action_deg) is not always reached.
"""

from __future__ import annotations

import sys

import numpy as np

from biplab import cli
from biplab.experiment import loop
from biplab.experiment.policies import OracleAgent
from biplab.experiment.config import ExperimentConfig
from biplab.record import MemorySink, RunInfo


def medians(n_strides: int, seed: int, oracle: bool) -> dict[str, float]:
    """Run one session (its agents replaced by ``OracleAgent``s when ``oracle``); return the execution-phase median
    iterations per joint."""
    config = ExperimentConfig(strides=(n_strides,), seed=seed)
    sink = MemorySink()
    sink.wants_checkpoints = False  # nothing here resumes
    sink.start_run(RunInfo("bench", seed, config.algorithm, config.to_dict()))
    session = loop.Session(config, 0, np.random.SeedSequence(seed).spawn(1)[0], "bench", sink)
    if oracle:
        session.agents = {key: OracleAgent.from_state_dict(agent.state_dict())
                          for key, agent in session.agents.items()}
    for phase, stride in session.strides_left():
        session.run_stride(phase, stride)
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
