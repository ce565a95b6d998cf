"""Schema-conformant synthetic rows (no simulator): for sink tests and for analysis tests that need a database."""

from __future__ import annotations

import numpy as np

from biplab.record.batch import EpisodeBatch, RunInfo


def synthetic_run(run_id: str = "run-0", seed: int = 0) -> RunInfo:
    """A RunInfo with a small config."""
    return RunInfo(run_id=run_id, seed=seed, algorithm="forgetting_q", config={"alpha": 0.5, "gamma": 0.9},
                   rrd_path=f"runs/{run_id}.rrd")


def synthetic_episode(run_id: str, *, phase: str = "learn", n_strides: int = 1, stride: int = 1,
                      leg: str = "right", joint: str = "hip", n_steps: int = 20, n_states: int = 6,
                      n_actions: int = 3, step0: int = 0, with_stride_rows: bool = False,
                      seed: int = 0) -> EpisodeBatch:
    """One episode's batch of plausible rows; with_stride_rows adds the stride's gait row and two detections."""
    rng = np.random.default_rng(seed)
    key = {"phase": [phase], "n_strides": [n_strides], "stride": [stride], "leg": [leg], "joint": [joint]}

    def rep(n):
        return {k: v * n for k, v in key.items()}

    it = np.arange(n_steps)
    state = rng.integers(0, n_states, n_steps)
    rand = rng.random(n_steps)
    explored = rand < 0.2
    reward = rng.normal(size=n_steps)
    zmp_x = rng.normal(0, 0.02, n_steps)
    zmp_x[::7] = np.nan  # no foot contact on some ticks
    steps = rep(n_steps) | {
        "iteration": it, "step": step0 + it, "sim_time_s": (step0 + it) * 0.01,
        "state": state, "action": rng.integers(0, n_actions, n_steps),
        "next_state": np.clip(state + 1, 0, n_states - 1), "angle_deg": rng.uniform(-30, 30, n_steps),
        "goal_deg": np.full(n_steps, 10.0), "reward": reward, "random_value": rand, "explored": explored,
        "q_value": rng.normal(size=n_steps), "zmp_x": zmp_x, "zmp_y": rng.normal(0, 0.02, n_steps),
        "zmp_inside": [None if np.isnan(x) else bool(abs(x) < 0.03) for x in zmp_x],
    }
    s, a = np.divmod(np.arange(n_states * n_actions), n_actions)
    q_values = rep(n_states * n_actions) | {"state": s, "action": a, "q": rng.normal(size=s.size)}
    episodes = key | {
        "iterations": [n_steps], "total_reward": [float(reward.sum())], "mean_random": [float(rand.mean())],
        "duration_s": [0.05], "sim_time_s": [(step0 + n_steps) * 0.01], "sim_start_s": [step0 * 0.01],
        "start_deg": [0.0], "goal_deg": [10.0],
        "reached_goal": [True], "lookup_misses": [0], "fell": [False], "end_reason": ["goal"], "stuck_moves": [0],
    }
    gait = detections = None
    if with_stride_rows:
        gait = {"phase": [phase], "n_strides": [n_strides], "stride": [stride], "torso_x": [0.1 * stride],
                "torso_y": [0.0], "torso_yaw_deg": [1.5], "distance_to_target": [2.0 - 0.1 * stride],
                "objects_reached": [0], "zmp_inside_ratio": [0.9], "fell": [False],
                "contact": ["left_foot / red_ball"], "contact_s": [0.5], "lost": [False]}
        detections = {"phase": [phase] * 2, "n_strides": [n_strides] * 2, "stride": [stride] * 2,
                      "step": [step0, step0 + 1], "label": ["red_ball", "blue_box"], "x0": [10.0, 100.0],
                      "y0": [20.0, 50.0], "x1": [40.0, 160.0], "y1": [60.0, 90.0], "range_m": [1.9, 2.5],
                      "bearing_deg": [-5.0, 12.0], "est_x": [1.9, 2.4], "est_y": [0.2, -0.5],
                      "true_x": [2.0, None], "true_y": [0.15, None]}
    return EpisodeBatch(run_id, episodes=episodes, steps=steps, q_values=q_values, gait=gait,
                        detections=detections)


def synthetic_lookup(n_strides: int = 1, leg: str = "right", joint: str = "hip", n_states: int = 6) -> dict:
    """Lookup rows of one joint: every state visited, next_state -1 for the last one."""
    states = list(range(n_states))
    return {"n_strides": [n_strides] * n_states, "leg": [leg] * n_states, "joint": [joint] * n_states,
            "state": states, "action": [s % 3 for s in states],
            "next_state": [s + 1 for s in states[:-1]] + [-1], "q_value": [0.5 * s for s in states]}
