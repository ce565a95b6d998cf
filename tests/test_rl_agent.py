"""JointAgent episode API: updates by hand, forgetting, schedules, stuck rule, lookup table, checkpoints."""

import math

import numpy as np
import pytest

from biplab.rl.agent import JointAgent, LookupEntry
from biplab.rl.config import AgentConfig
from biplab.rl.toy import LagJoint, run_episode

# exp(-0.1 * 20): the abs reward 20 deg short of the goal at 0.1/deg
R20 = math.exp(-2.0)


def small(**overrides) -> AgentConfig:
    """A [0, 30] deg joint, 1-deg bins (30 states), increments [-5, -2.5, 2.5, 5], lr 0.1, gamma 0.9, tolerance
    half a bin, a 0.02 s tick, the lookup table keeping the Q table's greedy action (the "backup" rule has its own
    tests below), Q starting at zero (the optimistic start has its own test)."""
    base = dict(lo_deg=0.0, hi_deg=30.0, learning_rate=0.1, gamma=0.9, reward_alpha=0.1, tie_break="lowest",
                bin_width_deg=1.0, max_step_deg=5.0, increments_per_side=2, goal_tolerance_deg=None, dt_s=0.02,
                lookup_values="q", q_init="zero")
    # paper rule with epsilon = decay = 1: threshold 1, every u < 1 exploits
    base.update(algorithm="paper_threshold", epsilon=1.0, epsilon_decay=1.0)
    base.update(overrides)
    return AgentConfig(**base)


def test_two_greedy_updates_by_hand():
    agent = JointAgent(small(), np.random.default_rng(0))
    agent.begin_episode(0.0, 20.0, "learn")
    d = agent.act(0.0)
    # all-zero row, ties -> lowest index 0, the -5 deg increment
    assert (d.state, d.action, d.increment_deg, d.explored, d.source) == (0, 0, -5.0, False, "greedy")
    assert d.q_values == (0.0, 0.0, 0.0, 0.0) and 0.0 <= d.random_value < 1.0
    t = agent.observe(0.0)  # pinned at the lower limit: s' = 0
    # r = exp(-2) = 0.1353...; target = r + 0.9 * 0 ; Q1 = 0 + 0.1 * r = 0.1 r
    assert t.reward == pytest.approx(R20, abs=1e-15)
    assert (t.next_state, t.reached_goal, t.distance_deg, t.updated) == (0, False, 20.0, True)
    assert t.q_value == pytest.approx(0.1 * R20, abs=1e-15)
    d = agent.act(0.0)
    assert d.action == 0 and d.q_values[0] == pytest.approx(0.1 * R20, abs=1e-15)
    t = agent.observe(0.0)
    # Q2 = Q1 + 0.1 * (r + 0.9 Q1 - Q1) = 0.1 r + 0.1 r - 0.01 * 0.1 r = 0.199 r
    assert t.q_value == pytest.approx(0.199 * R20, abs=1e-15)
    s = agent.end_episode()
    assert (s.phase, s.iterations, s.reached_goal, s.explorations, s.threshold) == ("learn", 2, False, 0, 1.0)
    assert s.total_reward == pytest.approx(2 * R20, abs=1e-15)


def test_an_optimistic_start_tries_a_states_actions_in_turn():
    # Q starts at 1 / (1 - 0.9) = 10 everywhere. From 10 deg (state 10), goal 20: the tie goes to action 0 (-5 deg),
    # landing at 5: r = exp(-1.5) = 0.22313, target r + 0.9 * 10 = 9.22313, Q = 10 + 0.1 * (9.22313 - 10) =
    # 9.922313, below the untried actions' 10, so the next decision in state 10 tries action 1 (-2.5 deg). With Q
    # starting at zero the first action's 0.1 r = 0.022313 is above the untried 0 and is chosen again.
    r = math.exp(-1.5)
    for q_init, second in (("optimistic", 1), ("zero", 0)):
        agent = JointAgent(small(q_init=q_init), np.random.default_rng(0))
        agent.begin_episode(10.0, 20.0, "learn")
        assert agent.act(10.0).action == 0
        t = agent.observe(5.0)
        expected = 10.0 + 0.1 * (r + 0.9 * 10.0 - 10.0) if q_init == "optimistic" else 0.1 * r
        assert t.q_value == pytest.approx(expected, abs=1e-12)
        d = agent.act(10.0)
        assert d.action == second and d.q_values[0] == pytest.approx(expected, abs=1e-12)
        agent.observe(10.0)


@pytest.mark.parametrize(("goal_value", "expected"), [("absorbing", 10.0), ("table", 1.0), ("held", 10.0)])
def test_goal_tick_target(goal_value, expected):
    # lr 1 so Q = target. Reaching the goal exactly: r = 1. absorbing: 1 / (1 - 0.9) = 10; table: 1 + 0.9 * 0 = 1
    agent = JointAgent(small(learning_rate=1.0, goal_value=goal_value), np.random.default_rng(0))
    agent.begin_episode(15.0, 20.0, "learn")
    agent.act(15.0)
    t = agent.observe(20.0)
    assert t.reached_goal and t.reward == 1.0
    assert t.q_value == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(("goal_value", "expected"), [("absorbing", 10 * math.exp(-0.2)),
                                                       ("held", math.exp(-0.2) + 9.0)])
def test_a_landing_off_the_goal_is_worth_less_for_ever_only_when_absorbing(goal_value, expected):
    # tolerance 2 deg, landing 2 deg short: r = exp(-0.2) = 0.819. absorbing: r / (1 - 0.9) = 8.19, a tenth less
    # than an exact landing's 10 for ever; held: r now, then the held goal's 1 a tick: r + 0.9 / 0.1 = 9.82
    agent = JointAgent(small(learning_rate=1.0, goal_value=goal_value, goal_tolerance_deg=2.0),
                       np.random.default_rng(0))
    agent.begin_episode(15.0, 20.0, "learn")
    agent.act(15.0)
    t = agent.observe(18.0)
    assert t.reached_goal and t.q_value == pytest.approx(expected, abs=1e-12)


def test_goal_tolerance_is_half_a_bin_by_default():
    agent = JointAgent(small(), np.random.default_rng(0))
    agent.begin_episode(0.0, 20.0)
    agent.act(0.0)
    assert agent.observe(19.5).reached_goal  # |20 - 19.5| = 0.5 <= 0.5
    agent.act(19.5)
    assert not agent.observe(19.49).reached_goal
    agent.end_episode()


def _one_step_episode(agent, phase="learn"):
    agent.begin_episode(0.0, 20.0, phase)
    agent.act(0.0)
    agent.observe(5.0)
    before = agent.q_table
    return agent.end_episode(), before


def test_paper_decay_forgets_by_epsilon_after_learning_episodes_only():
    agent = JointAgent(small(algorithm="paper_decay", epsilon=0.5), np.random.default_rng(1))
    _, before = _one_step_episode(agent)
    assert before.max() > 0
    np.testing.assert_array_equal(agent.q_table, 0.5 * before)  # Q <- epsilon * Q
    # execution leaves Q alone (no update, no forgetting)
    _, before = _one_step_episode(agent, "execute")
    np.testing.assert_array_equal(agent.q_table, before)


def test_execution_updates_q_when_configured():
    agent = JointAgent(small(algorithm="paper_decay", epsilon=0.5, execution_updates_q=True), np.random.default_rng(1))
    agent.begin_episode(0.0, 20.0, "execute")
    agent.act(0.0)
    t = agent.observe(5.0)
    # fallback greedy (lowest) action 0; r = exp(-1.5); Q = 0.1 * (r + 0.9 * 0)
    assert t.updated and t.q_value == pytest.approx(0.1 * math.exp(-1.5), abs=1e-15)
    before = agent.q_table
    agent.end_episode()
    np.testing.assert_array_equal(agent.q_table, 0.5 * before)
    assert agent.lookup(0) == LookupEntry(0, 5, pytest.approx(0.1 * math.exp(-1.5), abs=1e-15))


@pytest.mark.parametrize("algorithm", ["q_learning", "paper_threshold"])
def test_no_forgetting_without_paper_decay(algorithm):
    agent = JointAgent(small(algorithm=algorithm, epsilon=0.5), np.random.default_rng(1))
    _, before = _one_step_episode(agent)
    np.testing.assert_array_equal(agent.q_table, before)


def test_epsilon_schedules_per_learning_episode():
    # textbook: 0.9 * 0.5 ** k over learning episodes only; paper: constant 0.9 * 0.5 = 0.45; execution: NaN
    tb = JointAgent(small(algorithm="q_learning", epsilon=0.9, epsilon_decay=0.5), np.random.default_rng(2))
    pt = JointAgent(small(algorithm="paper_threshold", epsilon=0.9, epsilon_decay=0.5), np.random.default_rng(2))
    got_tb = [_one_step_episode(tb)[0].threshold for _ in range(3)]
    got_pt = [_one_step_episode(pt)[0].threshold for _ in range(3)]
    assert got_tb == [0.9, 0.45, 0.225] and got_pt == [0.45, 0.45, 0.45]
    assert math.isnan(_one_step_episode(tb, "execute")[0].threshold)
    assert tb.learning_episodes == 3
    assert _one_step_episode(tb)[0].threshold == 0.1125  # the execution episode did not advance k


def test_a_held_epsilon_starts_its_decay_after_the_hold():
    # epsilon_hold_episodes 2: episodes 0 and 1 (and 2, whose k - hold is 0) explore at 0.9, then 0.45, 0.225;
    # an execution episode in between does not count; paper_threshold's constant 0.45 ignores the hold.
    tb = JointAgent(small(algorithm="paper_decay", epsilon=0.9, epsilon_decay=0.5, epsilon_hold_episodes=2),
                    np.random.default_rng(2))
    got = [_one_step_episode(tb)[0].threshold for _ in range(3)]
    assert math.isnan(_one_step_episode(tb, "execute")[0].threshold)
    got += [_one_step_episode(tb)[0].threshold for _ in range(2)]
    assert got == [0.9, 0.9, 0.9, 0.45, 0.225]
    pt = JointAgent(small(algorithm="paper_threshold", epsilon=0.9, epsilon_decay=0.5, epsilon_hold_episodes=2),
                    np.random.default_rng(2))
    assert [_one_step_episode(pt)[0].threshold for _ in range(4)] == [0.45] * 4


def test_decisions_follow_an_independent_generator():
    # q_learning with epsilon 1, decay 1: explore always: u = random(), action = integers(4)
    agent = JointAgent(small(algorithm="q_learning"), np.random.default_rng(11))
    ref = np.random.default_rng(11)
    agent.begin_episode(10.0, 20.0)
    draws = []
    for _ in range(5):
        d = agent.act(10.0)
        u = ref.random()
        assert (d.random_value, d.action, d.explored, d.source) == (u, int(ref.integers(4)), True, "explore")
        draws.append(u)
        agent.observe(12.0)
    s = agent.end_episode()
    assert s.explorations == 5 and s.mean_random == pytest.approx(sum(draws) / 5, abs=1e-15)


def test_stuck_rule_forces_the_largest_step_toward_the_goal():
    # 1-s ticks, 3-s limit: the third consecutive tick in one state is forced, and every further one
    agent = JointAgent(small(dt_s=1.0, stuck_seconds=3.0), np.random.default_rng(0))
    agent.begin_episode(0.0, 20.0)
    sources = []
    for _ in range(4):
        d = agent.act(0.0)
        sources.append((d.source, d.action))
        agent.observe(0.0)  # the joint does not move (pinned)
    assert sources == [("greedy", 0), ("greedy", 0), ("forced", 3), ("forced", 3)]  # 3 = +5 deg
    assert math.isnan(d.random_value) and not d.explored and d.forced
    d = agent.act(4.0)  # left the state: the dwell count restarts
    assert d.source == "greedy"
    agent.observe(4.0)
    s = agent.end_episode()
    assert (s.stuck_moves, s.iterations) == (2, 5)
    # the forced ticks made no draw: mean over the 3 greedy draws only
    ref = np.random.default_rng(0)
    assert s.mean_random == pytest.approx(sum(ref.random() for _ in range(3)) / 3, abs=1e-15)


def test_stuck_rule_moves_down_toward_a_lower_goal():
    agent = JointAgent(small(dt_s=1.0, stuck_seconds=1.0), np.random.default_rng(0))
    agent.begin_episode(25.0, 5.0)
    d = agent.act(25.0)  # limit of 1 tick: the first tick is forced already
    assert (d.source, d.increment_deg) == ("forced", -5.0)
    agent.observe(20.0)
    assert agent.end_episode().stuck_moves == 1


def test_stuck_dwell_restarts_every_episode():
    agent = JointAgent(small(dt_s=1.0, stuck_seconds=2.0), np.random.default_rng(0))
    for _ in range(2):
        agent.begin_episode(0.0, 20.0)
        assert agent.act(0.0).source == "greedy"
        agent.observe(0.0)
        agent.end_episode()


def test_lookup_table_records_greedy_after_update_and_execution_reads_it():
    agent = JointAgent(small(), np.random.default_rng(0))
    agent.begin_episode(0.0, 20.0, "learn")
    agent.act(0.0)  # greedy (lowest) -5
    agent.observe(0.0)
    agent.end_episode()
    assert agent.lookup(0) == LookupEntry(action=0, next_state=0, q_value=pytest.approx(0.1 * R20, abs=1e-15))
    assert agent.lookup(7) is None and list(agent.lookup_table()) == [0]
    q_before = agent.q_table
    agent.begin_episode(0.0, 20.0, "execute")
    d = agent.act(0.0)  # state 0 is in the table
    assert (d.source, d.action, d.explored) == ("lookup", 0, False) and math.isnan(d.random_value)
    t = agent.observe(0.0)
    assert t.reward == pytest.approx(R20, abs=1e-15) and not t.updated
    d = agent.act(7.5)  # state 7 is not: greedy of the all-zero row (lowest) and a miss
    assert (d.source, d.action) == ("fallback", 0)
    agent.observe(2.5)
    s = agent.end_episode()
    assert (s.lookup_misses, s.iterations, s.explorations) == (1, 2, 0) and math.isnan(s.mean_random)
    np.testing.assert_array_equal(agent.q_table, q_before)


def test_backup_lookup_values_by_hand_and_untouched_by_forgetting():
    # paper_decay, epsilon 0.5: Q halves after every learning episode and half the decisions explore; the test
    # moves the joint itself, so the values below do not depend on which action was drawn (goal 20, held goal)
    agent = JointAgent(small(algorithm="paper_decay", epsilon=0.5, goal_value="held", lookup_values="backup"),
                       np.random.default_rng(5))

    def episode(start, landing):
        agent.begin_episode(start, 20.0, "learn")
        action = agent.act(start).action
        agent.observe(landing)
        agent.end_episode()
        return action

    a1 = episode(10.0, 15.0)  # r = exp(-0.5); nothing tried from 15 yet: L = r
    assert agent.lookup(10) == LookupEntry(a1, 15, pytest.approx(math.exp(-0.5), abs=1e-15))
    episode(15.0, 20.0)  # reaches the goal: r = 1, held: 1 + 0.9 / 0.1 = 10
    assert agent.lookup(15).q_value == pytest.approx(10.0, abs=1e-12)
    a3 = episode(10.0, 15.0)  # r + 0.9 * 10, however much Q has forgotten of state 15 by now
    assert agent.lookup(10) == LookupEntry(a3, 15, pytest.approx(math.exp(-0.5) + 9.0, abs=1e-12))
    assert agent.q_table[15].max() == pytest.approx(0.1 * 10.0 * 0.5 ** 2, abs=1e-12)  # lr 0.1, halved twice
    a4 = episode(10.0, 12.0)  # another action, a worse landing: exp(-0.8), 12 untried
    assert a4 != a3  # (this generator's draw; the test needs two actions tried in state 10)
    assert agent.lookup(10) == LookupEntry(a3, 15, pytest.approx(math.exp(-0.5) + 9.0, abs=1e-12))
    # the values travel in a checkpoint, and one written before they existed loads as "none tried"
    clone = JointAgent.from_state_dict(agent.state_dict())
    assert clone.lookup(10) == agent.lookup(10)
    old = agent.state_dict()
    del old["lookup_values"]
    assert np.isnan(JointAgent.from_state_dict(old).state_dict()["lookup_values"]).all()


def test_lookup_next_state_is_that_of_the_greedy_action():
    # always explore; afterwards every stored row is the argmax of its Q row with the next state seen after it
    agent = JointAgent(small(algorithm="q_learning"), np.random.default_rng(4))
    joint = LagJoint(0.0, 30.0, tau_s=1e-3)
    for _ in range(5):
        run_episode(agent, joint, 0.0, 20.0, "learn", max_iterations=60)
    q = agent.q_table
    table = agent.lookup_table()
    assert len(table) > 5
    for state, entry in table.items():
        assert entry.action == int(np.argmax(q[state])) and entry.q_value == q[state].max()
        assert entry.next_state == agent._next_seen[state, entry.action] >= 0


def test_episode_order_is_enforced():
    agent = JointAgent(small(), np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="no open episode"):
        agent.act(0.0)
    with pytest.raises(ValueError, match="unknown phase 'test'; known: learn, execute"):
        agent.begin_episode(0.0, 20.0, "test")
    with pytest.raises(ValueError, match=r"goal_deg 40.0 outside \[lo_deg, hi_deg\] = \[0.0, 30.0\]"):
        agent.begin_episode(0.0, 40.0)
    agent.begin_episode(0.0, 20.0)
    with pytest.raises(RuntimeError, match="while an episode is open"):
        agent.begin_episode(0.0, 20.0)
    with pytest.raises(RuntimeError, match="observe called without a preceding act"):
        agent.observe(1.0)
    agent.act(0.0)
    with pytest.raises(RuntimeError, match="act called twice"):
        agent.act(0.0)
    with pytest.raises(RuntimeError, match="between act and observe"):
        agent.end_episode()
    with pytest.raises(TypeError, match="numpy.random.Generator"):
        JointAgent(small(), np.random.RandomState(0))  # type: ignore[arg-type]


def test_start_at_goal_counts_as_reached():
    agent = JointAgent(small(), np.random.default_rng(0))
    agent.begin_episode(19.8, 20.0)
    assert agent.is_goal(19.8)
    s = agent.end_episode()
    assert (s.iterations, s.reached_goal) == (0, True)


def _drive(agent, angles):
    """Act/observe along fixed angles; returns the decisions' reprs (repr keeps NaN comparable)."""
    out = []
    for a, b in zip(angles, angles[1:]):
        out.append(repr(agent.act(a)))
        out.append(repr(agent.observe(b)))
    return out


def test_checkpoint_round_trip_mid_episode():
    cfg = AgentConfig(algorithm="paper_decay", lo_deg=-15.0, hi_deg=100.0, dt_s=0.5, stuck_seconds=1.5)
    joint = LagJoint(cfg.lo_deg, cfg.hi_deg)
    agent = JointAgent(cfg, np.random.default_rng(99), name="right_hip")
    for _ in range(4):
        run_episode(agent, joint, -15.0, 15.0, "learn", max_iterations=80)
    agent.begin_episode(-15.0, 15.0, "learn")
    _drive(agent, [-15.0, -12.0, -12.0])
    state = agent.state_dict()
    clone = JointAgent.from_state_dict(state)
    assert clone.name == "right_hip" and clone.learning_episodes == 4
    path = [-12.0, -12.0, -9.0, -4.0, -4.0, 1.0, 6.0]
    driven = _drive(clone, path)
    assert driven == _drive(agent, path)
    # one forced tick: the third in state -12 deg (-4 deg is held for two ticks only)
    assert sum("source='forced'" in line for line in driven) == 1
    assert repr(clone.end_episode()) == repr(agent.end_episode())
    np.testing.assert_array_equal(clone.q_table, agent.q_table)
    later = [run_episode(a, joint, -15.0, 15.0, "learn", 80)[1] for a in (agent, clone)]
    assert later[0] == later[1]
    assert agent.state_dict()["rng"] == clone.state_dict()["rng"]
    # the snapshot taken earlier was not changed by what followed
    assert state["learning_episodes"] == 4 and state["episode"]["iterations"] == 2


def test_load_state_dict_into_an_existing_agent_and_config_mismatch():
    cfg = small(algorithm="q_learning", epsilon=0.5)
    agent = JointAgent(cfg, np.random.default_rng(3))
    _one_step_episode(agent)
    other = JointAgent(cfg, np.random.default_rng(12345))
    other.load_state_dict(agent.state_dict())
    agent.begin_episode(0.0, 20.0)
    other.begin_episode(0.0, 20.0)
    assert _drive(agent, [0.0, 2.0, 4.0, 9.0]) == _drive(other, [0.0, 2.0, 4.0, 9.0])
    wrong = JointAgent(small(algorithm="q_learning", epsilon=0.6, gamma=0.5), np.random.default_rng(3))
    with pytest.raises(ValueError, match="^checkpoint config differs in: epsilon, gamma$"):
        wrong.load_state_dict(agent.state_dict())


def _cycling_agent(break_cycles):
    """An agent whose lookup table holds a two-state cycle: up at -9 deg, down at -5 deg (goal 0, tolerance 1)."""
    import numpy as np

    from biplab.rl import AgentConfig, JointAgent

    cfg = AgentConfig(lo_deg=-20.0, hi_deg=20.0, bin_width_deg=2.0, max_step_deg=4.0, increments_per_side=1,
                      goal_tolerance_deg=1.0, break_cycles=break_cycles)
    agent = JointAgent(cfg, np.random.default_rng(0))
    up, down = int(np.argmax(agent.increments)), int(np.argmin(agent.increments))  # +4 and -4 deg
    agent._lookup_action[:] = up  # every state goes up ...
    agent._lookup_action[7] = down  # ... but bin 7 = [-6, -4) goes back down, into bin 5 = [-10, -8): a cycle
    return agent


def _run(agent, start, ticks=40):
    angle = start
    agent.begin_episode(angle, 0.0, "execute")
    for _ in range(ticks):
        d = agent.act(angle)
        angle += d.increment_deg  # an ideal joint moves the whole increment
        if agent.observe(angle).reached_goal:
            break
    return agent.end_episode()


def test_execution_breaks_a_cycle_in_the_lookup_table():
    # From -9: +4 -> -5 (bin 7) -> -4 back to -9 (bin 5, already left): forced +4 -> -5, then bin 7 again (left
    # before): forced +4 -> -1, within the 1-deg tolerance of 0. Four ticks, two of them forced.
    summary = _run(_cycling_agent(True), -9.0)
    assert summary.reached_goal and summary.iterations == 4 and summary.stuck_moves == 2
    # Without the rule the joint cycles -9 -5 -9 -5 ... until the tick budget ends.
    summary = _run(_cycling_agent(False), -9.0)
    assert not summary.reached_goal and summary.iterations == 40 and summary.stuck_moves == 0


def test_execution_breaks_a_self_loop_where_the_action_cannot_move_the_joint():
    # Every state goes up but bin 5 = [-10, -8), which goes down (-4 deg) into a wall at -9 deg: the joint stays.
    # The second decision finds it where the first did (moved 0 < 1 deg, a quarter of the 4-deg increment): forced
    # +4 -> -5 (bin 7: up) -> -1, within the 1-deg tolerance. Three iterations, one forced.
    def run(agent, ticks=40):
        angle = -9.0
        agent.begin_episode(angle, 0.0, "execute")
        for _ in range(ticks):
            d = agent.act(angle)
            angle = max(-9.0, angle + d.increment_deg)  # the wall
            if agent.observe(angle).reached_goal:
                break
        return agent.end_episode()

    def agent(break_cycles):
        a = _cycling_agent(break_cycles)
        a._lookup_action[7] = a._lookup_action[0]  # bin 7 goes up too
        a._lookup_action[5] = int(np.argmin(a.increments))  # bin 5 pushes into the wall
        return a

    summary = run(agent(True))
    assert summary.reached_goal and summary.iterations == 3 and summary.stuck_moves == 1
    summary = run(agent(False))  # without the rule it pushes into the wall until the tick budget ends
    assert not summary.reached_goal and summary.iterations == 40 and summary.stuck_moves == 0
