"""A pure toy joint (first-order lag) and a tick loop, so the learn/execute cycle runs without MuJoCo.

This is a test bench for the agent, not the experiment loop: the real loop lives elsewhere and drives the
MuJoCo biped through the same act/observe calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from biplab.rl.agent import EpisodeSummary, JointAgent


@dataclass(frozen=True)
class LagJoint:
    """First-order lag servo: each tick the angle closes a fraction 1 - exp(-dt/tau) of the gap to the command."""

    lo_deg: float
    hi_deg: float
    # Control tick and servo time constant (s); tau << dt gives a joint that nearly follows every command.
    dt_s: float = 0.02
    tau_s: float = 0.004

    @property
    def gain(self) -> float:
        """Fraction of the command gap closed per tick (dimensionless, in (0, 1))."""
        return 1.0 - math.exp(-self.dt_s / self.tau_s)

    def step(self, angle_deg: float, command_deg: float) -> float:
        """Angle (deg) after one tick toward a command clipped to the joint's range."""
        target = min(max(command_deg, self.lo_deg), self.hi_deg)
        return angle_deg + self.gain * (target - angle_deg)


def run_episode(
    agent: JointAgent, joint: LagJoint, start_deg: float, goal_deg: float, phase: str, max_iterations: int = 500
) -> tuple[EpisodeSummary, list[float]]:
    """Drive one episode tick by tick (command = angle + increment); returns the summary and the angles visited."""
    agent.begin_episode(start_deg, goal_deg, phase)
    angle = start_deg
    angles = [angle]
    reached = agent.is_goal(angle)
    while not reached and len(angles) <= max_iterations:
        decision = agent.act(angle)
        angle = joint.step(angle, angle + decision.increment_deg)
        angles.append(angle)
        reached = agent.observe(angle).reached_goal
    return agent.end_episode(), angles
