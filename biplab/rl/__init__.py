"""Pure reinforcement-learning core: tabular joint agents with the paper's forgetting rules (numpy + stdlib only).

Never imports dm_control, mujoco, biplab.sim, biplab.vision or any I/O library (tests/test_rl_imports.py).
"""

from biplab.rl.agent import Decision, EpisodeSummary, JointAgent, LookupEntry, Transition
from biplab.rl.algorithms import ALGORITHMS, Algorithm, Selection, get_algorithm, select_action
from biplab.rl.config import AgentConfig
from biplab.rl.schedule import JOINTS, LEGS, agent_key, stride_schedule, validate_joint_order, validate_leg_order

__all__ = [
    "ALGORITHMS",
    "AgentConfig",
    "Algorithm",
    "Decision",
    "EpisodeSummary",
    "JOINTS",
    "JointAgent",
    "LEGS",
    "LookupEntry",
    "Selection",
    "Transition",
    "agent_key",
    "get_algorithm",
    "select_action",
    "stride_schedule",
    "validate_joint_order",
    "validate_leg_order",
]
