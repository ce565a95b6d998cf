"""A small synthetic biplab database for the analysis tests (no simulator).

Two runs of one configuration (seeds 0 and 1), sessions of 2 and 3 strides, each learning then executing; per
stride, episodes of both legs' hip, knee and ankle. What the tests can rely on, by construction:
- in odd strides the left leg's episodes start first (its ticks come before the right leg's), in even strides the
  right leg's: the episode numbers must follow the ticks, not the leg;
- a learning hip episode whose 3 + seed % 5 ticks come out as 7 ends without reaching its goal: the hip's cap is 7;
- every Q row of state 0 is zero (a state never updated), and every execution episode of an agent (leg and joint)
  ends with one and the same matrix (execution does not update Q);
- execution draws no random values (NULL random_value and mean_random);
- the control tick is 10 ms (steps' sim_time_s = step x 0.01).
"""

from __future__ import annotations

import numpy as np

from biplab.record import DuckDBSink
from biplab.record.synthetic import synthetic_episode, synthetic_run

HIP_CAP = 7


def make_db(path, run_ids=("run-a", "run-b"), strides=(2, 3), cap_reason="window"):
    with DuckDBSink(path) as sink:
        for k, run_id in enumerate(run_ids):
            sink.start_run(synthetic_run(run_id, seed=k))
            step, seed = 0, 100 * k
            for n in strides:
                frozen: dict = {}
                for phase in ("learn", "execute"):
                    for stride in range(1, n + 1):
                        legs = ("left", "right") if stride % 2 else ("right", "left")
                        for leg in legs:
                            for joint in ("hip", "knee", "ankle"):
                                seed += 1
                                n_steps = 3 + seed % 5
                                b = synthetic_episode(run_id, phase=phase, n_strides=n, stride=stride, leg=leg,
                                                      joint=joint, n_steps=n_steps, step0=step, seed=seed)
                                q = np.asarray(b.q_values["q"], float)
                                q[np.asarray(b.q_values["state"]) == 0] = 0.0
                                if phase == "execute":
                                    q = frozen.setdefault((leg, joint), q)
                                    b.steps["random_value"] = [None] * n_steps  # execution draws none
                                    b.episodes["mean_random"] = [None]
                                b.q_values["q"] = q
                                if joint == "hip" and phase == "learn" and n_steps == HIP_CAP:
                                    b.episodes["reached_goal"] = [False]
                                    b.episodes["end_reason"] = [cap_reason]  # "window": a capped episode (v2's)
                                sink.write_episode(b)
                                step += n_steps
            sink.finish_run(run_id, "complete")
    return path
