"""The ablation's checks and table, on hand-made results (the sessions themselves are measured, not tested)."""

import subprocess
import sys

from biplab.experiment.ablation import table, verdicts


def _row(falls, zmp, sim, it=None):
    return dict(falls_per_stride=falls, zmp_inside_ratio=zmp, stride_sim_s=sim,
                iterations_median=None if it is None else dict(zip(("hip", "knee", "ankle"), it)))


GOOD = {"pattern": _row(0.0, 0.99, 2.0), "random": _row(0.9, 0.5, 6.0, (30, 40, 30)),
        "learnt": _row(0.0, 0.95, 2.1, (5, 6, 5)), "oracle": _row(0.0, 0.96, 2.0, (4, 6, 4))}


def test_verdicts_follow_the_issue_thresholds():
    assert verdicts(GOOD) == {"random_worse": True, "learnt_iterations_le_1.25x_oracle": True,
                              "learnt_zmp_ge_0.9x_pattern": True, "no_falls_learnt_oracle": True}
    bad = dict(GOOD, learnt=_row(0.04, 0.89, 2.1, (5, 8, 5)),  # knee 8 > 1.25 x 6; 0.89 < 0.9 x 0.99
               random=_row(0.0, 0.80, 2.7, (5, 6, 5)))  # 2.7 < 1.3 x 2.1 and 0.80 > 0.89 - 0.1
    assert verdicts(bad) == {"random_worse": False, "learnt_iterations_le_1.25x_oracle": False,
                             "learnt_zmp_ge_0.9x_pattern": False, "no_falls_learnt_oracle": False}


def test_table_counts_seeds_passing():
    text = table({1: GOOD, 2: dict(GOOD, oracle=_row(0.04, 0.9, 2.0, (4, 6, 4)))})
    assert "| 1 | pattern | 0.00 | 0.990 | 2.00 | - |" in text
    assert "| 2 | learnt | 0.00 | 0.950 | 2.10 | 5/6/5 |" in text
    assert "| no_falls_learnt_oracle | 1 of 2 |" in text and "| random_worse | 2 of 2 |" in text


def test_bad_table_argument_is_one_line_exit_2(tmp_path):
    out = subprocess.run([sys.executable, "-m", "biplab.experiment.ablation", "--table", f"1={tmp_path}/none.json"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1


def test_the_stuck_rule_moves_a_joint_on_after_its_limit_and_counts_it():
    import numpy as np

    from biplab.experiment import loop, policies
    from biplab.experiment.config import ExperimentConfig
    from biplab.record import MemorySink, RunInfo

    config = ExperimentConfig(strides=(1,), vision=False, seed=4, stuck_seconds=0.05)  # 5 ticks
    sink = MemorySink()
    sink.wants_checkpoints = False
    sink.start_run(RunInfo("stuck", 4, config.algorithm, config.to_dict()))
    session = loop.Session(config, 0, np.random.SeedSequence(4).spawn(1)[0], "stuck", sink)
    policies.use(session, "random", 4)
    session.run_stride("learn", 1)
    ep = sink.frame("episodes")
    assert len(ep) == 6 and (ep.iterations <= 5).all()
    stuck = ep[ep.end_reason == "stuck"]
    # an iteration lasts at least a tick, and the limit cuts the one under way short: 1 to 5 of them
    assert len(stuck) >= 3 and stuck.iterations.between(1, 5).all() and (stuck.stuck_moves > 0).all()
    assert (stuck.reached_goal | stuck.fell).all()
    # the goal-ended ones got there within the limit, with no stuck move
    goal = ep[ep.end_reason == "goal"]
    assert (goal.stuck_moves == 0).all() and goal.reached_goal.all()
    assert len(sink.frame("steps")) == ep.iterations.sum()  # the stuck rule's moves are not the agent's iterations
