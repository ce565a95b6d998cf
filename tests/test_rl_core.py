"""Hand-computed checks of the pure pieces: discretisation, action set, reward (5), update (6), forgetting."""

import math

import numpy as np
import pytest

from biplab.rl.config import AgentConfig
from biplab.rl.core import (
    absorbing_target,
    action_increments,
    bin_centre,
    decayed_epsilon,
    discretise,
    forget,
    greedy_action,
    greedy_actions,
    minimum_iterations,
    q_update,
    reward,
    state_of,
    td_target,
    toward_goal_action,
)


def test_update_eq6_by_hand():
    # Q(s,a)=0.5, r=0.8, gamma=0.9, max_a' Q(s',a')=1.0, lr=0.1:
    # target = 0.8 + 0.9 * 1.0 = 1.7; Q <- 0.5 + 0.1 * (1.7 - 0.5) = 0.62
    q = np.array([[0.5, 0.0], [1.0, 0.25]])
    target = td_target(0.8, float(q[1].max()), 0.9)
    assert target == pytest.approx(1.7, abs=1e-15)
    new = q_update(q, 0, 0, target, 0.1)
    assert new[0, 0] == pytest.approx(0.62, abs=1e-15)
    # only (0, 0) changes, and the input table is untouched (functional update)
    assert new[0, 1] == 0.0 and new[1, 0] == 1.0 and new[1, 1] == 0.25
    assert q[0, 0] == 0.5


def test_update_with_unit_learning_rate_replaces_by_target():
    # lr = 1: Q <- target exactly; lr = 0.5: halfway, 0.5 + 0.5 * (1.7 - 0.5) = 1.1
    q = np.array([[0.5]])
    assert q_update(q, 0, 0, 1.7, 1.0)[0, 0] == pytest.approx(1.7, abs=1e-15)
    assert q_update(q, 0, 0, 1.7, 0.5)[0, 0] == pytest.approx(1.1, abs=1e-15)


def test_absorbing_target_is_geometric_sum():
    # r = 0.8 held forever with gamma = 0.9: 0.8 / (1 - 0.9) = 8.0; gamma = 0 gives r itself
    assert absorbing_target(0.8, 0.9) == pytest.approx(8.0, abs=1e-12)
    assert absorbing_target(0.8, 0.0) == 0.8


def test_reward_abs_and_signed_forms():
    # alpha = 0.1/deg, goal 20 deg: 10 deg short -> exp(-1) in both forms
    assert reward(20.0, 10.0, 0.1) == pytest.approx(math.exp(-1.0), abs=1e-15)
    assert reward(20.0, 10.0, 0.1, "signed") == pytest.approx(0.36787944117144233, abs=1e-15)
    # 10 deg past the goal: abs -> exp(-1) again, signed (literal eq. 5) -> exp(+1) = 2.718..., above 1
    assert reward(20.0, 30.0, 0.1, "abs") == pytest.approx(0.36787944117144233, abs=1e-15)
    assert reward(20.0, 30.0, 0.1, "signed") == pytest.approx(2.718281828459045, abs=1e-15)
    # at the goal both give exp(0) = 1
    assert reward(20.0, 20.0, 0.1) == 1.0 and reward(20.0, 20.0, 0.1, "signed") == 1.0
    with pytest.raises(ValueError, match="unknown reward form 'square'"):
        reward(20.0, 10.0, 0.1, "square")


def test_forgetting_scales_the_whole_table():
    # Q <- 0.9 * Q: [[1, -2], [0.5, 0]] -> [[0.9, -1.8], [0.45, 0]]; 1 keeps, 0 wipes
    q = np.array([[1.0, -2.0], [0.5, 0.0]])
    np.testing.assert_allclose(forget(q, 0.9), [[0.9, -1.8], [0.45, 0.0]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(forget(q, 1.0), q)
    np.testing.assert_array_equal(forget(q, 0.0), np.zeros((2, 2)))
    assert q[0, 0] == 1.0  # input untouched


def test_decayed_epsilon_schedule():
    # 0.9 * 0.95 ** k: k=0 -> 0.9, k=1 -> 0.855, k=2 -> 0.9 * 0.9025 = 0.81225
    assert decayed_epsilon(0.9, 0.95, 0) == 0.9
    assert decayed_epsilon(0.9, 0.95, 1) == pytest.approx(0.855, abs=1e-15)
    assert decayed_epsilon(0.9, 0.95, 2) == pytest.approx(0.81225, abs=1e-15)


def test_discretisation_edges():
    # Table 2 hip range -15..100 deg with 1-deg bins: 115 bins, bin k = [-15 + k, -14 + k)
    cfg = AgentConfig(lo_deg=-15.0, hi_deg=100.0, bin_width_deg=1.0)
    assert cfg.n_states == 115
    assert state_of(cfg, -15.0) == 0
    assert state_of(cfg, -14.0001) == 0
    assert state_of(cfg, -14.0) == 1
    assert state_of(cfg, 15.0) == 30
    assert state_of(cfg, 99.999) == 114
    assert state_of(cfg, 100.0) == 114  # the upper bound belongs to the last bin
    assert state_of(cfg, -40.0) == 0 and state_of(cfg, 250.0) == 114  # outside: clipped to the edge bins
    # floating-point edges: 0.3 / 0.1 = 2.9999999999999996, still bin 3
    assert discretise(0.3, 0.0, 0.1, 10) == 3
    assert discretise(0.29, 0.0, 0.1, 10) == 2


def test_last_bin_may_be_narrower():
    # [0, 25] with 10-deg bins: [0,10), [10,20), [20,25] -> 3 bins, centres 5, 15, 22.5
    cfg = AgentConfig(lo_deg=0.0, hi_deg=25.0, bin_width_deg=10.0)
    assert cfg.n_states == 3
    assert [bin_centre(cfg, s) for s in range(3)] == [5.0, 15.0, 22.5]
    assert state_of(cfg, 25.0) == 2


def test_action_increments_default_and_options():
    np.testing.assert_array_equal(action_increments(5.0, 2, False), [-5.0, -2.5, 2.5, 5.0])
    np.testing.assert_array_equal(action_increments(5.0, 2, True), [-5.0, -2.5, 0.0, 2.5, 5.0])
    np.testing.assert_array_equal(action_increments(3.0, 1, False), [-3.0, 3.0])
    np.testing.assert_allclose(action_increments(3.0, 3, False), [-3, -2, -1, 1, 2, 3], rtol=0, atol=1e-15)


def test_toward_goal_action_takes_the_largest_step():
    inc = action_increments(5.0, 2, False)
    assert toward_goal_action(inc, 15.0, 0.0) == 3  # +5
    assert toward_goal_action(inc, -5.0, 0.0) == 0  # -5
    assert toward_goal_action(inc, 0.0, 0.0) == 3  # at the goal: upward
    assert toward_goal_action(inc, 3.0, 0.0) == 2  # +2.5 lands 0.5 short, +5 2 past
    assert toward_goal_action(inc, 3.75, 0.0) == 3  # a tie (1.25 either way): the larger step
    assert toward_goal_action(inc, -1.0, 0.0) == 1  # -2.5 overshoots by 1.5, +2.5 would miss by 3.5


def test_greedy_ties():
    q_row = np.array([1.0, 3.0, 3.0, 0.0])
    np.testing.assert_array_equal(greedy_actions(q_row), [1, 2])
    rng = np.random.default_rng(0)
    assert greedy_action(q_row, "lowest", rng) == 1
    ref = np.random.default_rng(7)
    expected = [1, 2][ref.integers(2)]
    assert greedy_action(q_row, "random", np.random.default_rng(7)) == expected
    # a decided row makes no draw
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    assert greedy_action(np.array([0.0, 2.0, 1.0]), "random", rng) == 1
    assert rng.bit_generator.state == before
    with pytest.raises(ValueError, match="unknown tie_break 'first'"):
        greedy_action(q_row, "first", rng)


def test_minimum_iterations():
    # hip from -15 to 15 with 5-deg steps: ceil(30 / 5) = 6; 20 deg with 3-deg steps: ceil(6.67) = 7
    assert minimum_iterations(-15.0, 15.0, 5.0) == 6
    assert minimum_iterations(0.0, 20.0, 3.0) == 7
    assert minimum_iterations(20.0, 0.0, 3.0) == 7
    # with a 0.5-deg tolerance: ceil(29.5 / 5) = 6, ceil(9.5 / 5) = 2, ceil(10.5 / 5) = 3
    assert minimum_iterations(-15.0, 15.0, 5.0, 0.5) == 6
    assert minimum_iterations(0.0, 10.0, 5.0, 0.5) == 2
    assert minimum_iterations(0.0, 11.0, 5.0, 0.5) == 3
    assert minimum_iterations(0.0, 0.2, 5.0, 0.5) == 0
