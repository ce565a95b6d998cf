"""The library's defaults are the experiment's: an rl.AgentConfig made with no arguments learns as the experiment's
agents do (only the joint's range is the experiment's to give), at the simulator's control tick."""

import dataclasses

from biplab.experiment.config import ExperimentConfig
from biplab.rl import AgentConfig
from biplab.sim import walk_to_object


def test_agent_defaults_equal_the_experiment_defaults():
    experiment, agent = ExperimentConfig(), AgentConfig()
    shared = {f.name for f in dataclasses.fields(AgentConfig)} & {f.name for f in dataclasses.fields(ExperimentConfig)}
    assert shared >= {"algorithm", "epsilon", "epsilon_decay", "gamma", "learning_rate", "bin_width_deg",
                      "increments_per_side", "goal_tolerance_deg"}
    # max_step_deg: the agent's largest action, the experiment's action_deg; the experiment's own max_step_deg is
    # its servo's rate, at most 4 deg a 10 ms tick (issue 11)
    shared -= {"max_step_deg"}
    assert {k: getattr(agent, k) for k in shared} == {k: getattr(experiment, k) for k in shared}
    assert agent.max_step_deg == experiment.action_deg == 6.0 and experiment.max_step_deg == 2.0
    assert (agent.algorithm, agent.dt_s) == ("paper_decay", 0.01)
    assert agent.dt_s == walk_to_object.CONTROL_TIMESTEP


def test_the_experiment_agent_differs_from_the_default_only_in_its_range():
    made = ExperimentConfig().agent_config("left", "knee", control_dt=walk_to_object.CONTROL_TIMESTEP)
    assert made == dataclasses.replace(AgentConfig(), lo_deg=made.lo_deg, hi_deg=made.hi_deg)
    assert (made.lo_deg, made.hi_deg) == (-100.0, 100.0)  # Table 2's knee, 0..100 deg, measured from the goal


def test_the_vision_goal_defaults_to_the_experiment_rate():
    from biplab.experiment.vision_goal import VisionGoal

    assert VisionGoal().period_s == 1.0 / ExperimentConfig().vision_rate_hz == 0.5
