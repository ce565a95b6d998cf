"""Baseline policies beside the learning agents, for the ablation (``biplab.experiment.ablation``) and the floor
benchmark (``biplab.experiment.bench_minimum``).

Each is a ``JointAgent`` whose choice is replaced, so that the agent's bookkeeping (iterations, rewards, the
episode's end) is counted as for a learning agent and the loop needs no second path:

- ``OracleAgent``: every iteration, the action that lands the joint nearest its goal (the largest step toward it
  that does not overshoot: the fewest iterations the action set allows);
- ``RandomAgent``: a uniformly drawn action every iteration, from its own generator.

The ``pattern`` policy has no agents at all: the session's ``policy`` attribute tells the loop to let the pattern
generator play the swing (``use``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from biplab.rl import JointAgent
from biplab.rl.core import toward_goal_action

POLICIES = ("agent", "pattern", "random", "oracle")


class OracleAgent(JointAgent):
    """A joint agent whose every choice lands the joint nearest its goal (no table read decides it)."""

    def begin_episode(self, start_deg: float, goal_deg: float, phase: str = "learn") -> None:
        self.goal_deg = goal_deg
        super().begin_episode(start_deg, goal_deg, phase)

    def act(self, current_deg: float):
        decision = super().act(current_deg)
        action = toward_goal_action(self.increments, self.goal_deg, current_deg)
        return dataclasses.replace(decision, action=action, increment_deg=float(self.increments[action]),
                                   random_value=float("nan"), explored=False, source="forced")


class RandomAgent(JointAgent):
    """A joint agent whose every choice is drawn uniformly from its increments (``policy_rng``)."""

    policy_rng: np.random.Generator

    def act(self, current_deg: float):
        decision = super().act(current_deg)
        action = int(self.policy_rng.integers(len(self.increments)))
        return dataclasses.replace(decision, action=action, increment_deg=float(self.increments[action]),
                                   random_value=float("nan"), explored=True, source="explore")


def use(session, policy: str, seed: int = 0) -> None:
    """Give ``session`` the baseline ``policy`` (one of ``POLICIES``; "agent" leaves it as it is)."""
    if policy not in POLICIES:
        raise ValueError(f"policy: unknown {policy!r}; known: {', '.join(POLICIES)}")
    session.policy = policy
    if policy in ("random", "oracle"):
        cls = OracleAgent if policy == "oracle" else RandomAgent
        streams = np.random.SeedSequence([seed, 11]).spawn(len(session.agents))
        agents = {}
        for (key, agent), ss in zip(session.agents.items(), streams):
            agents[key] = cls.from_state_dict(agent.state_dict())
            agents[key].policy_rng = np.random.default_rng(ss)
        session.agents = agents
