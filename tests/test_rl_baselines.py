"""The four baselines' updates against numbers worked by hand, world_changed, and their checkpoints.

The hand-worked agent: a [0, 3] deg joint in 1-deg bins (3 states: [0,1), [1,2), [2,3)), actions -1 and +1 deg,
goal 2.5 deg with a tolerance of half a bin, the abs reward exp(-0.1 * |goal - angle|), lr 0.5, gamma 0.9, ties
to the lowest index. The tests choose the angles the joint reaches, so the next states are theirs to set.
"""

import math

import numpy as np
import pytest

from biplab.rl.agent import JointAgent
from biplab.rl.config import AgentConfig
from biplab.rl.core import decay_toward, policy_probability, repeated_update
from biplab.rl.toy import LagJoint, run_episode

R1 = math.exp(-0.1)  # 1 deg short of the goal
R2 = math.exp(-0.2)  # 2 deg short


def tiny(algorithm: str, **overrides) -> AgentConfig:
    base = dict(algorithm=algorithm, lo_deg=0.0, hi_deg=3.0, bin_width_deg=1.0, max_step_deg=1.0,
                increments_per_side=1, goal_tolerance_deg=None, learning_rate=0.5, gamma=0.9, reward_alpha=0.1,
                tie_break="lowest", epsilon=0.0, epsilon_decay=1.0, dt_s=0.01, q_init="zero")
    base.update(overrides)
    return AgentConfig(**base)


def tick(agent: JointAgent, at: float, to: float):
    d = agent.act(at)
    return d, agent.observe(to)


# ----- the pure pieces ---------------------------------------------------------------------------------------
def test_decay_toward_by_hand():
    q = np.array([[1.0, 2.0], [3.0, 4.0]])
    q0 = np.array([[0.0, 1.0], [1.0, 0.0]])
    # Q + 0.25 (Q0 - Q): 1 - 0.25, 2 - 0.25, 3 - 0.5, 4 - 1
    np.testing.assert_allclose(decay_toward(q, q0, 0.25), [[0.75, 1.75], [2.5, 3.0]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(decay_toward(q, q0, 0.0), q)
    np.testing.assert_array_equal(decay_toward(q, q0, 1.0), q0)


def test_repeated_update_by_hand():
    q = np.array([[2.0, 0.0], [0.0, 0.0]])
    # pi = 1/4: repeated 4 times, x = 0.5 ** 4 = 0.0625: 0.0625 * 2 + 0.9375 * 10 = 9.5
    assert repeated_update(q, 0, 0, 10.0, 0.5, 0.25)[0, 0] == pytest.approx(9.5, abs=1e-15)
    # the same as four plain updates toward a held target: 2 -> 6 -> 8 -> 9 -> 9.5
    # pi = 1 is eq. (6): 2 + 0.5 * (10 - 2) = 6
    assert repeated_update(q, 0, 0, 10.0, 0.5, 1.0)[0, 0] == 6.0
    # pi = 0.75: x = 0.5 ** (4/3)
    x = 0.5 ** (4.0 / 3.0)
    assert repeated_update(q, 0, 0, 10.0, 0.5, 0.75)[0, 0] == pytest.approx(2 * x + 10 * (1 - x), abs=1e-14)
    with pytest.raises(ValueError, match=r"probability must lie in \(0, 1\]"):
        repeated_update(q, 0, 0, 10.0, 0.5, 0.0)


def test_policy_probability_by_hand():
    row = np.array([1.0, 1.0, 0.0])
    # epsilon 0.3 over 3 actions: 0.1 each from exploring; the greedy 0.7 split over the two tied (random ties)
    assert policy_probability(row, 0, 0.3, "random") == pytest.approx(0.1 + 0.35, abs=1e-15)
    assert policy_probability(row, 1, 0.3, "random") == pytest.approx(0.1 + 0.35, abs=1e-15)
    assert policy_probability(row, 2, 0.3, "random") == pytest.approx(0.1, abs=1e-15)
    # lowest index takes the whole greedy share
    assert policy_probability(row, 0, 0.3, "lowest") == pytest.approx(0.8, abs=1e-15)
    assert policy_probability(row, 1, 0.3, "lowest") == pytest.approx(0.1, abs=1e-15)


# ----- q_decay -----------------------------------------------------------------------------------------------
def test_q_decay_two_ticks_by_hand():
    agent = JointAgent(tiny("q_decay", q_decay_rate=0.1), np.random.default_rng(0))
    agent.begin_episode(0.5, 2.5)
    d, t = tick(agent, 0.5, 1.5)  # state 0, action 0 (all ties, lowest), to state 1
    # decay of an all-zero table changes nothing; Q[0,0] = 0 + 0.5 * (R1 + 0.9 * 0)
    assert (d.state, d.action, t.next_state) == (0, 0, 1)
    assert t.q_value == pytest.approx(0.5 * R1, abs=1e-15)
    d, t = tick(agent, 1.5, 0.5)  # state 1, action 0, back to state 0
    # decay first: Q[0,0] = 0.5 R1 - 0.1 * 0.5 R1 = 0.45 R1; then Q[1,0] = 0.5 * (R2 + 0.9 * 0.45 R1)
    expected = np.zeros((3, 2))
    expected[0, 0] = 0.45 * R1
    expected[1, 0] = 0.5 * R2 + 0.5 * 0.9 * 0.45 * R1
    np.testing.assert_allclose(agent.q_table, expected, rtol=0, atol=1e-15)
    agent.end_episode()


def test_q_decay_toward_a_nonzero_initial_table():
    agent = JointAgent(tiny("q_decay", q_decay_rate=0.5), np.random.default_rng(0))
    state = agent.state_dict()
    state["q0"] = np.full((3, 2), 2.0)
    state["q"] = np.full((3, 2), 2.0)
    state["q"][1, 1] = 4.0  # the greedy action of state 1
    agent.load_state_dict(state)
    agent.begin_episode(1.5, 2.5)
    d, t = tick(agent, 1.5, 2.5)  # reaches the goal: r = 1, the absorbing target 1 / (1 - 0.9) = 10
    assert (d.action, t.reached_goal, t.reward) == (1, True, 1.0)
    # decay: every 2 stays 2, Q[1,1] = 4 + 0.5 (2 - 4) = 3; update: 3 + 0.5 (10 - 3) = 6.5
    expected = np.full((3, 2), 2.0)
    expected[1, 1] = 6.5
    np.testing.assert_allclose(agent.q_table, expected, rtol=0, atol=1e-14)


# ----- ruql ---------------------------------------------------------------------------------------------------
def test_ruql_two_ticks_by_hand():
    # epsilon 0.5 held (decay 1): explore with probability 0.5, then a uniform one of the 2 actions.
    # Seed 11's first draws: u < 0.5 (explore) and integers(2) = 1; the next u >= 0.5 (greedy).
    ref = np.random.default_rng(11)
    assert ref.random() < 0.5 and ref.integers(2) == 1 and ref.random() >= 0.5
    agent = JointAgent(tiny("ruql", epsilon=0.5), np.random.default_rng(11))
    agent.begin_episode(0.5, 2.5)
    d, t = tick(agent, 0.5, 1.5)
    assert (d.source, d.action, t.next_state) == ("explore", 1, 1)
    # pi(0, 1) = 0.5 / 2 = 0.25 (action 1 is not the lowest-index greedy one): x = 0.5 ** 4 = 1/16
    # Q[0,1] = (1/16) * 0 + (15/16) * (R1 + 0.9 * 0)
    q01 = 15 / 16 * R1
    assert t.q_value == pytest.approx(q01, abs=1e-15)
    d, t = tick(agent, 1.5, 0.5)
    assert (d.source, d.action, t.next_state) == ("greedy", 0, 0)
    # pi(1, 0) = 0.25 + 0.5 = 0.75: x = 0.5 ** (4/3); target R2 + 0.9 * max Q[0] = R2 + 0.9 q01
    x = 0.5 ** (4 / 3)
    assert t.q_value == pytest.approx((1 - x) * (R2 + 0.9 * q01), abs=1e-15)
    agent.end_episode()


def test_ruql_forced_tick_is_a_plain_update():
    # The stuck rule overrides the policy: the joint took that action with probability 1, so eq. (6) itself.
    agent = JointAgent(tiny("ruql", epsilon=0.5, dt_s=1.0, stuck_seconds=1.0), np.random.default_rng(0))
    agent.begin_episode(0.5, 2.5)
    d, t = tick(agent, 0.5, 1.5)
    assert d.source == "forced" and d.action == 1  # +1 deg, toward the goal
    assert t.q_value == pytest.approx(0.5 * R1, abs=1e-15)


# ----- dyna_q_plus --------------------------------------------------------------------------------------------
def test_dyna_q_plus_two_ticks_by_hand():
    # epsilon 0: a u is drawn per tick (never explores), then a (2, 2) block for the 2 planning steps.
    # Seed 3: the second tick's two planning draws pick tried state 0, then tried state 1.
    ref = np.random.default_rng(3)
    ref.random(), ref.random((2, 2)), ref.random()
    assert [int(u * 2) for u in ref.random((2, 2))[:, 0]] == [0, 1]
    agent = JointAgent(tiny("dyna_q_plus", planning_steps=2, kappa=0.1), np.random.default_rng(3))
    agent.begin_episode(0.5, 2.5)
    tick(agent, 0.5, 1.5)  # (0, 0) -> state 1, R1
    # real: Q[0,0] = 0.5 R1; the only tried pair is (0,0), tau 0 (no bonus), planned twice toward R1 + 0.9 * 0:
    # 0.5 R1 -> 0.75 R1 -> 0.875 R1
    assert agent.q_table[0, 0] == pytest.approx(0.875 * R1, abs=1e-15)
    tick(agent, 1.5, 0.5)  # (1, 0) -> state 0, R2
    # real: Q[1,0] = 0.5 * (R2 + 0.9 * 0.875 R1)
    q10 = 0.5 * (R2 + 0.9 * 0.875 * R1)
    # plan (0, 0): tried 1 tick ago: bonus 0.1 * sqrt(1); target R1 + 0.1 + 0.9 * q10
    q00 = 0.875 * R1 + 0.5 * (R1 + 0.1 + 0.9 * q10 - 0.875 * R1)
    # plan (1, 0): tried this tick, tau 0; target R2 + 0.9 * q00
    q10 = q10 + 0.5 * (R2 + 0.9 * q00 - q10)
    expected = np.zeros((3, 2))
    expected[0, 0], expected[1, 0] = q00, q10
    np.testing.assert_allclose(agent.q_table, expected, rtol=0, atol=1e-15)
    agent.end_episode()


def test_dyna_q_plus_bonus_grows_with_the_square_root_of_tau():
    # gamma 0: targets do not bootstrap. One planning step a tick; seed 0 plans state 1 on ticks 2-4 and state 0
    # on tick 5, when (0, 0) was last tried 4 ticks before.
    ref = np.random.default_rng(0)
    picks = []
    for k in range(5):
        ref.random()
        picks.append(int(ref.random((1, 2))[0, 0] * (1 if k == 0 else 2)))
    assert picks == [0, 1, 1, 1, 0]
    agent = JointAgent(tiny("dyna_q_plus", gamma=0.0, planning_steps=1, kappa=0.1), np.random.default_rng(0))
    agent.begin_episode(0.5, 2.5)
    tick(agent, 0.5, 1.5)  # (0, 0), R1; real 0.5 R1, planned (tau 0) 0.75 R1
    for _ in range(4):
        tick(agent, 1.5, 1.5)  # (1, 0) -> state 1, R1 each time
    # tick 5's plan: Q[0,0] = 0.75 R1 + 0.5 * (R1 + 0.1 * sqrt(4) - 0.75 R1)
    assert agent.q_table[0, 0] == pytest.approx(0.75 * R1 + 0.5 * (R1 + 0.2 - 0.75 * R1), abs=1e-15)
    # (1, 0): real updates at ticks 2-5 and planned at ticks 2-4, always with tau 0: seven updates toward R1,
    # each halving the gap: 0.5, 0.75, 0.875, ... of R1, 1 - 0.5 ** 7 after the seventh
    assert agent.q_table[1, 0] == pytest.approx((1 - 0.5**7) * R1, abs=1e-15)
    agent.end_episode()


def test_dyna_q_plus_plans_the_absorbing_target_of_a_goal_tick():
    agent = JointAgent(tiny("dyna_q_plus", planning_steps=1, kappa=0.0), np.random.default_rng(0))
    agent.begin_episode(1.5, 2.5)
    d, t = tick(agent, 1.5, 2.5)  # (1, 0) reaches the goal: r = 1, target 1 / (1 - 0.9) = 10
    assert t.reached_goal
    # real: 0 + 0.5 * 10 = 5; planned once: 5 + 0.5 * (10 - 5) = 7.5
    assert agent.q_table[1, 0] == pytest.approx(7.5, abs=1e-13)


# ----- restart_oracle and world_changed ----------------------------------------------------------------------
def _learnt(algorithm: str, seed: int = 4, episodes: int = 6, **overrides) -> JointAgent:
    cfg = AgentConfig(algorithm=algorithm, bin_width_deg=1.0, max_step_deg=5.0, goal_tolerance_deg=None,
                      dt_s=0.02, **overrides)
    agent = JointAgent(cfg, np.random.default_rng(seed))
    joint = LagJoint(cfg.lo_deg, cfg.hi_deg)
    for _ in range(episodes):
        run_episode(agent, joint, -15.0, 15.0, "learn", max_iterations=200)
    return agent


def test_restart_oracle_resets_tables_and_schedule():
    agent = _learnt("restart_oracle", epsilon_decay=0.5)
    learnt = agent.q_table != agent.config.initial_q
    assert agent.learning_episodes == 6 and learnt.any() and agent.lookup_table()
    agent.world_changed()
    assert agent.learning_episodes == 0 and agent.lookup_table() == {}
    np.testing.assert_array_equal(agent.q_table, np.full_like(agent.q_table, agent.config.initial_q))  # Q0 again
    agent.begin_episode(-15.0, 15.0)
    summary = agent.end_episode()
    assert summary.threshold == 0.9  # epsilon * 0.5 ** 0: the first episode's again (it was 0.9 * 0.5 ** 6)


def test_restart_oracle_mid_episode_takes_the_first_threshold():
    agent = _learnt("restart_oracle", epsilon_decay=0.5)
    agent.begin_episode(-15.0, 15.0)
    agent.act(-15.0)
    agent.world_changed()
    agent.observe(-10.0)
    assert agent.end_episode().threshold == 0.9


@pytest.mark.parametrize("algorithm", ["paper_threshold", "paper_decay", "q_learning", "q_decay", "dyna_q_plus",
                                       "ruql"])
def test_world_changed_is_a_no_op_for_the_others(algorithm):
    agent = _learnt(algorithm)
    before = agent.state_dict()
    agent.world_changed()
    _assert_same_state(agent.state_dict(), before)


def test_restart_oracle_is_q_learning_until_told():
    a, b = _learnt("q_learning", episodes=10), _learnt("restart_oracle", episodes=10)
    np.testing.assert_array_equal(a.q_table, b.q_table)
    assert a.lookup_table() == b.lookup_table()


# ----- checkpoints --------------------------------------------------------------------------------------------
def _assert_same_state(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    for key in want:
        if isinstance(want[key], np.ndarray):
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
            assert got[key].dtype == want[key].dtype, key
        else:
            assert got[key] == want[key], key


@pytest.mark.parametrize("algorithm", ["q_decay", "dyna_q_plus", "ruql", "restart_oracle"])
def test_checkpoint_round_trip_of_the_new_state(algorithm):
    agent = _learnt(algorithm, epsilon_decay=0.9)
    agent.begin_episode(-15.0, 15.0)
    tick(agent, -15.0, -11.0)
    state = agent.state_dict()
    if algorithm == "dyna_q_plus":
        assert state["ticks"] > 0 and (state["last_tried"] >= 0).sum() > 1 and state["model_reward"].any()
    clone = JointAgent.from_state_dict(state)
    _assert_same_state(clone.state_dict(), state)
    joint = LagJoint(-15.0, 100.0)
    angle = -11.0
    for _ in range(30):  # the rest of the episode, one joint step at a time for both
        d1, d2 = agent.act(angle), clone.act(angle)
        assert repr(d1) == repr(d2)
        nxt = joint.step(angle, angle + d1.increment_deg)
        assert repr(agent.observe(nxt)) == repr(clone.observe(nxt))
        angle = nxt
    assert repr(agent.end_episode()) == repr(clone.end_episode())
    agent.world_changed(), clone.world_changed()
    _assert_same_state(clone.state_dict(), agent.state_dict())


def test_a_checkpoint_without_the_new_state_loads():
    # written before the baselines existed: no q0, model or tick clock; the fresh agent's are kept
    agent = _learnt("q_learning")
    state = agent.state_dict()
    for key in ("q0", "model_reward", "model_terminal", "last_tried", "ticks"):
        del state[key]
    for key in ("q_decay_rate", "planning_steps", "kappa"):
        del state["config"][key]
    clone = JointAgent.from_state_dict(state)
    np.testing.assert_array_equal(clone.q_table, agent.q_table)
    assert clone.state_dict()["ticks"] == 0
