"""The oracle of ``python -m biplab.experiment.bench_minimum``: a JointAgent subclass (no patched class) that always
lands its joint nearest its goal, while the episode is counted as any agent's."""

import numpy as np

from biplab.experiment.bench_minimum import OracleAgent
from biplab.rl import AgentConfig, JointAgent


def test_the_oracle_lands_nearest_the_goal_and_counts_the_episode():
    base = JointAgent(AgentConfig(lo_deg=-40.0, hi_deg=40.0), np.random.default_rng(0), name="left_knee")
    agent = OracleAgent.from_state_dict(base.state_dict())  # the same tables and generator state
    assert list(agent.increments) == [-6.0, -4.0, -2.0, 2.0, 4.0, 6.0]  # the default: 6 deg, three per side
    agent.begin_episode(-30.0, 0.0, "learn")
    angle, sent = -30.0, []
    while True:
        d = agent.act(angle)
        sent.append(d.increment_deg)
        angle += d.increment_deg  # a plant that moves the whole increment
        if agent.observe(angle).reached_goal:
            break
    assert sent == [6.0, 6.0, 6.0, 6.0, 6.0]  # -30 -> -24 -> -18 -> -12 -> -6 -> 0
    summary = agent.end_episode()
    assert summary.iterations == 5 and summary.reached_goal
    agent.begin_episode(10.0, 0.0, "execute")
    assert agent.act(10.0).increment_deg == -6.0  # to 4 deg off
    base.begin_episode(10.0, 0.0, "execute")
    assert base.act(10.0).source == "fallback"  # JointAgent itself is untouched: its empty table has no entry


def test_the_random_policy_draws_every_increment_from_its_own_generator():
    from biplab.experiment.policies import RandomAgent

    base = JointAgent(AgentConfig(lo_deg=-40.0, hi_deg=40.0), np.random.default_rng(0), name="left_knee")
    agent = RandomAgent.from_state_dict(base.state_dict())
    agent.policy_rng = np.random.default_rng(5)
    expected = np.random.default_rng(5).integers(6, size=200)  # the same stream, drawn by hand
    agent.begin_episode(-30.0, 0.0, "execute")  # even in execution: no lookup table decides
    picks = []
    for _ in range(200):
        d = agent.act(-30.0)
        picks.append(d.action)
        assert d.increment_deg == agent.increments[d.action]
        agent.observe(-30.0)
    assert picks == expected.tolist() and set(picks) == set(range(6))
