"""AgentConfig: validation messages name the field, from_dict rejects unknown keys, derived values."""

import pytest

from biplab.rl.config import ALGORITHM_NAMES, AgentConfig


@pytest.mark.parametrize("field", ["epsilon", "epsilon_decay", "gamma"])
@pytest.mark.parametrize("value", [-0.01, 1.01])
def test_unit_interval_fields(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must lie in \[0, 1\], got {value}$"):
        AgentConfig(**{field: value})


@pytest.mark.parametrize(
    "field", ["learning_rate", "reward_alpha", "bin_width_deg", "max_step_deg", "dt_s", "stuck_seconds"]
)
@pytest.mark.parametrize("value", [0.0, -1.0, float("inf")])
def test_positive_fields(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be positive and finite"):
        AgentConfig(**{field: value})


@pytest.mark.parametrize("value", [-1, 2.5, True, "3"])
def test_epsilon_hold_episodes_is_a_non_negative_int(value):
    with pytest.raises(ValueError, match=rf"^epsilon_hold_episodes must be an int >= 0, got {value!r}$"):
        AgentConfig(epsilon_hold_episodes=value)


def test_bounds_of_unit_interval_are_allowed():
    cfg = AgentConfig(epsilon=0.0, epsilon_decay=1.0, gamma=0.0)
    assert (cfg.epsilon, cfg.epsilon_decay, cfg.gamma) == (0.0, 1.0, 0.0)
    assert AgentConfig(gamma=1.0, goal_value="table").gamma == 1.0
    with pytest.raises(ValueError, match="gamma must be below 1 when q_init is 'optimistic'"):
        AgentConfig(gamma=1.0, goal_value="table", q_init="optimistic")


def test_the_optimistic_initial_q_is_the_most_a_pair_can_be_worth():
    # No reward exceeds 1, so no return exceeds 1 + gamma + gamma^2 + ... = 1 / (1 - gamma).
    assert AgentConfig(q_init="optimistic").initial_q == pytest.approx(10.0)  # gamma 0.9
    assert AgentConfig(gamma=0.5, q_init="optimistic").initial_q == pytest.approx(2.0)
    assert AgentConfig().initial_q == 0.0  # the default
    with pytest.raises(ValueError, match="unknown q_init 'high'; known: zero, optimistic"):
        AgentConfig(q_init="high")


@pytest.mark.parametrize("goal_value", ["absorbing", "held"])
def test_gamma_one_with_an_infinite_goal_value_is_rejected(goal_value):
    with pytest.raises(ValueError, match=f"gamma must be below 1 when goal_value is '{goal_value}'"):
        AgentConfig(gamma=1.0, goal_value=goal_value)


def test_unknown_algorithm_lists_known():
    known = "paper_threshold, paper_decay, q_learning, q_decay, dyna_q_plus, ruql, restart_oracle"
    with pytest.raises(ValueError, match=f"unknown algorithm 'sarsa'; known: {known}$"):
        AgentConfig(algorithm="sarsa")


@pytest.mark.parametrize(
    ("field", "value"), [("reward_form", "square"), ("tie_break", "first"), ("goal_value", "zero")]
)
def test_unknown_named_options(field, value):
    with pytest.raises(ValueError, match=rf"^unknown {field} '{value}'; known: "):
        AgentConfig(**{field: value})


@pytest.mark.parametrize(("lo", "hi"), [(10.0, 10.0), (20.0, 10.0)])
def test_lo_must_be_below_hi(lo, hi):
    with pytest.raises(ValueError, match=rf"^lo_deg must be below hi_deg, got lo_deg={lo}, hi_deg={hi}$"):
        AgentConfig(lo_deg=lo, hi_deg=hi)


@pytest.mark.parametrize("value", [0, -2, 1.5, True])
def test_increments_per_side(value):
    with pytest.raises(ValueError, match="^increments_per_side must be"):
        AgentConfig(increments_per_side=value)


def test_goal_tolerance():
    with pytest.raises(ValueError, match="^goal_tolerance_deg must be None or >= 0"):
        AgentConfig(goal_tolerance_deg=-0.1)
    assert AgentConfig().tolerance_deg == 2.0  # the experiment's
    assert AgentConfig(bin_width_deg=2.0, goal_tolerance_deg=None).tolerance_deg == 1.0  # None: half a bin
    assert AgentConfig(goal_tolerance_deg=0.25).tolerance_deg == 0.25


def test_stuck_ticks():
    # 10 s at the 0.01-s tick = 1000 ticks; 10 s at 0.3 s = floor(33.3) = 33; shorter than a tick -> 1
    assert AgentConfig().stuck_ticks == 1000
    assert AgentConfig(dt_s=0.3).stuck_ticks == 33
    assert AgentConfig(dt_s=0.1, stuck_seconds=0.3).stuck_ticks == 3  # 0.3 / 0.1 = 2.9999999999999996
    assert AgentConfig(dt_s=1.0, stuck_seconds=0.5).stuck_ticks == 1


def test_frozen():
    cfg = AgentConfig()
    with pytest.raises(AttributeError):
        cfg.epsilon = 0.1  # type: ignore[misc]


def test_from_dict_round_trip_and_unknown_keys():
    cfg = AgentConfig(algorithm="paper_decay", epsilon=0.7, lo_deg=0.0, hi_deg=40.0)
    assert AgentConfig.from_dict(cfg.to_dict()) == cfg
    assert AgentConfig.from_dict({"gamma": 0.5}).gamma == 0.5
    with pytest.raises(ValueError, match="^unknown AgentConfig keys: alpha, lambda_$"):
        AgentConfig.from_dict({"lambda_": 0.9, "alpha": 0.1, "gamma": 0.5})


def test_algorithm_names_match_the_registry():
    from biplab.rl.algorithms import ALGORITHMS

    assert tuple(ALGORITHMS) == ALGORITHM_NAMES


def test_baseline_fields():
    with pytest.raises(ValueError, match=r"^q_decay_rate must lie in \[0, 1\], got 1.5$"):
        AgentConfig(q_decay_rate=1.5)
    with pytest.raises(ValueError, match="^kappa must be >= 0 and finite, got -0.1$"):
        AgentConfig(kappa=-0.1)
    for bad in (-1, 2.0, True):
        with pytest.raises(ValueError, match="^planning_steps must be an int >= 0"):
            AgentConfig(planning_steps=bad)
    with pytest.raises(ValueError, match=r"^learning_rate must be at most 1 for ruql"):
        AgentConfig(algorithm="ruql", learning_rate=1.5)
    assert AgentConfig(algorithm="q_learning", learning_rate=1.5).learning_rate == 1.5  # eq. (6) allows it
    assert AgentConfig(q_decay_rate=0.0, kappa=0.0, planning_steps=0).planning_steps == 0
