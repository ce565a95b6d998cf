"""The forgetting study: its grid as a sweep plan (the change part of a run's identity), its analysis on a small
database of known scores (numbers worked by hand), and the command end to end on a tiny grid."""

import json
import subprocess
import sys

import duckdb
import pytest

from biplab.experiment.config import ExperimentConfig
from biplab.record import DuckDBSink, EpisodeBatch, RunInfo
from biplab.record.schema import TABLES
from biplab.rl.config import ALGORITHM_NAMES
from biplab.study import forgetting, grid
from biplab.sweep import merge

N, AT = 12, 7  # strides per run; the change at the middle one, 12 // 2 + 1
# after-change stride scores per run (every stride before the change scores 10); None: the biped fell there
AFTER = {
    ("q_learning", 0): [12, 10, 10, 10, 10, 10],  # back within 10 % of 10 at the 2nd stride: 4 episodes
    ("q_learning", 1): [30, 10, 10, 10, 10, 10],  # when the 30 leaves the five-stride window: 6th, 12 episodes
    ("q_learning", 2): [11.5] * 6,  # 15 % above, never back: censored at 6 strides, 12 episodes
    ("paper_decay", 0): [9, 9, 9, 9, 9, None],  # below the level: back at once, 2 episodes; a fall at stride 12
    ("paper_decay", 1): [9] * 6,
    ("paper_decay", 2): [12] * 6,  # 20 % above, never back: 12 episodes
}


def test_the_grid_is_one_run_per_seed_change_and_algorithm():
    plan = grid.study_plan([0, 1], None, None, strides=20)
    assert grid.algorithm_names() == ALGORITHM_NAMES
    assert len(plan.tasks) == 2 * 3 * len(ALGORITHM_NAMES)
    assert plan.tasks[0].run_id == f"{ALGORITHM_NAMES[0]}-none-s0" and plan.tasks[-1].run_id.endswith("-s1")
    task = next(t for t in plan.tasks if t.run_id == "q_learning-weak_servo-s1")
    cfg = ExperimentConfig.from_mapping(task.config)
    assert (cfg.strides, cfg.execute, cfg.vision, cfg.change, cfg.change_at(20)) == ((20,), False, False,
                                                                                      "weak_servo", 11)
    assert not {"seed", "algorithm", "change"} & set(plan.base) and plan.base["study"] == "forgetting"
    # The study's schedule decays from the first stride (no hold), 0.9 * 0.99 ** (k * 25 / 20): 0.9 at the first
    # stride, 0.9 * 0.99 ** 12.5 = 0.794 at the change's (k = 10), unless --set gives another.
    assert (cfg.epsilon_hold_for(20), cfg.epsilon_decay_for(20)) == (0, pytest.approx(0.99 ** 1.25, abs=1e-12))
    assert 0.9 * cfg.epsilon_decay_for(20) ** 10 == pytest.approx(0.794, abs=1e-3)
    held = grid.study_plan([0], ["q_learning"], ["none"], 20, sets={"epsilon_hold_share": 0.5}).tasks[0].config
    assert ExperimentConfig.from_mapping(held).epsilon_hold_for(20) == 10
    for bad, match in [(dict(algorithms=["sarsa"]), "--algorithms: unknown sarsa"),
                       (dict(changes=["flood"]), "--changes: unknown flood"), (dict(strides=3), "--strides")]:
        with pytest.raises(ValueError, match=match):
            grid.study_plan([0], **{"algorithms": None, "changes": None, **bad})


def test_each_algorithm_runs_at_its_tuned_values_unless_set_for_all():
    assert set(grid.TUNED) == set(ALGORITHM_NAMES)  # every algorithm had the tuning budget
    plan = grid.study_plan([0], ["paper_threshold", "q_learning", "dyna_q_plus"], ["none"], strides=8)
    cfg = {t.config["algorithm"]: t.config for t in plan.tasks}
    assert (cfg["paper_threshold"]["learning_rate"], cfg["q_learning"]["learning_rate"]) == (0.8, 0.2)
    assert (cfg["dyna_q_plus"]["learning_rate"], cfg["dyna_q_plus"]["kappa"]) == (0.5, 0.001)
    assert "learning_rate" not in plan.base and plan.base["tuned"]["paper_threshold"] == {"learning_rate": 0.8}
    fixed = grid.study_plan([0], ["paper_threshold", "q_learning"], ["none"], strides=8, sets={"learning_rate": 0.5})
    assert {t.config["learning_rate"] for t in fixed.tasks} == {0.5} and fixed.base["learning_rate"] == 0.5


def test_a_study_database_takes_more_seeds_but_refuses_another_run_shape(tmp_path):
    merge.SweepDB(tmp_path, grid.study_plan([0], ["q_learning"], ["none"], 8).sweep_key).close()
    merge.SweepDB(tmp_path, grid.study_plan([0, 1, 2], None, ["none", "new_goals"], 8).sweep_key).close()
    with pytest.raises(merge.SweepMismatchError, match="strides"):
        merge.SweepDB(tmp_path, grid.study_plan([0], ["q_learning"], ["none"], 10).sweep_key)


def _stride_batch(run_id, stride, score):
    legs, joints = ["left", "right"], ["hip", "knee", "ankle"]
    keys = [(leg, joint) for leg in legs for joint in joints]
    fell = score is None
    # a half-integer score: the left leg's episodes one tick under it, the right leg's one over (whole ticks)
    iterations = [0] * 6 if fell else [int(score // 1) if leg == "left" else int(2 * score - score // 1)
                                       for leg, _ in keys]
    episodes = dict(phase=["learn"] * 6, n_strides=[N] * 6, stride=[stride] * 6, leg=[k[0] for k in keys],
                    joint=[k[1] for k in keys], iterations=iterations, total_reward=[0.0] * 6,
                    mean_random=[0.5] * 6, duration_s=[0.1] * 6, sim_time_s=[float(stride)] * 6,
                    start_deg=[0.0] * 6, goal_deg=[1.0] * 6, reached_goal=[not fell] * 6, lookup_misses=[0] * 6,
                    fell=[fell] * 6, end_reason=["fall" if fell else "goal"] * 6, stuck_moves=[0] * 6,
                    sim_start_s=[stride - 0.5] * 6)
    empty = {name: {c.name: [] for c in TABLES[name].batch_columns} for name in ("steps", "q_values")}
    events = None
    if stride == AT and "weak_servo" in run_id:
        events = dict(phase=["learn"], n_strides=[N], stride=[AT], step=[AT * 100], sim_time_s=[7.0],
                      kind=["weak_servo"], detail=['{"share": 0.4}'])
    return EpisodeBatch(run_id, episodes=episodes, steps=empty["steps"], q_values=empty["q_values"], events=events)


@pytest.fixture(scope="module")
def known_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "biplab.duckdb"
    with DuckDBSink(path) as sink:
        for (algorithm, seed), after in AFTER.items():
            run_id = grid.run_id(algorithm, "weak_servo", seed)
            cfg = ExperimentConfig(strides=(N,), seed=seed, algorithm=algorithm, change="weak_servo",
                                   execute=False, vision=False)
            sink.start_run(RunInfo(run_id, seed, algorithm, cfg.to_dict()))
            for stride, score in enumerate([10] * (AT - 1) + after, start=1):
                sink.write_episode(_stride_batch(run_id, stride, score))
            sink.finish_run(run_id, "complete")
    return path


def test_the_cells_of_known_scores(known_db):
    cells, table = forgetting.analyse(known_db, reps=500)
    by = {c["algorithm"]: c for c in cells}
    assert set(by) == {"paper_decay", "q_learning"} and {c["change"] for c in cells} == {"weak_servo"}
    q, p = by["q_learning"], by["paper_decay"]
    assert (q["seeds"], q["change_stride"], q["strides_after"]) == (3, AT, 6)
    # q_learning: 18 scores after, sorted 10 x 10, 11.5 x 6, 12, 30; the IQM drops 4 at each end: (6 x 10 + 4 x 11.5)
    # / 10. paper_decay: 17 (the fall's stride left out), 9 x 11, 12 x 6; 4 dropped at each end: (7 x 9 + 2 x 12) / 9
    assert q["iqm_iterations_after"] == pytest.approx(10.6)
    assert p["iqm_iterations_after"] == pytest.approx(87 / 9)
    assert q["iqm_iterations_before"] == p["iqm_iterations_before"] == pytest.approx(10.0)
    assert q["recovery_episodes"] == pytest.approx((4 + 12 + 12) / 3) and q["not_recovered"] == 1  # n = 3: no trim
    assert p["recovery_episodes"] == pytest.approx((2 + 2 + 12) / 3) and p["not_recovered"] == 1
    assert (p["falls"], p["falls_before"], q["falls"]) == (1, 0, 0)
    # per joint, paper_decay's seeds 9, 9, 12 after; q_learning's 10.33, 13.33, 11.5: x < y in 3 + 3 + 1 of 9 pairs
    assert p["probability_of_improvement_over_q_learning"] == pytest.approx(7 / 9)
    assert q["probability_of_improvement_over_q_learning"] == 0.5
    for c in cells:
        lo, hi = c["ci95"]
        assert lo <= c["iqm_iterations_after"] <= hi
        lo, hi = c["recovery_episodes_ci95"]
        assert lo <= c["recovery_episodes"] <= hi
    assert sorted(table["run_id"]) == sorted(sum((c["run_ids"] for c in cells), []))  # every seed's run, traceable
    assert [c["algorithm"] for c in forgetting.fastest(cells)["weak_servo"]] == ["paper_decay"]


def test_a_change_without_its_event_row_is_refused(known_db, tmp_path):
    copy = tmp_path / "copy.duckdb"
    copy.write_bytes(known_db.read_bytes())
    con = duckdb.connect(str(copy))
    con.execute("DELETE FROM events WHERE run_id = 'q_learning-weak_servo-s1'")
    con.close()
    with pytest.raises(ValueError, match="q_learning-weak_servo-s1 has a change but no events row"):
        forgetting.analyse(copy, reps=100)


def _study(*args):
    return subprocess.run([sys.executable, "-m", "biplab.study", "forgetting", *args], capture_output=True,
                          text=True)


def test_the_command_runs_a_tiny_grid_through_the_sweep(tmp_path):
    out = tmp_path / "study"
    args = ["--seeds", "1", "--algorithms", "q_learning", "--changes", "none", "weak_servo", "--strides", "4",
            "--out", str(out), "--json"]
    proc = _study(*args)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [(c["algorithm"], c["change"], c["seeds"]) for c in result["cells"]] == [
        ("q_learning", "none", 1), ("q_learning", "weak_servo", 1)]
    assert result["complete"] == 2 and result["runs"] == ["q_learning-none-s0", "q_learning-weak_servo-s0"]
    text = (out / "study.md").read_text()
    assert "ground-truth navigation" in text and "| weak_servo | q_learning | 1 |" in text
    for stem in ("iterations_none", "iterations_weak_servo", "recovery"):
        assert (out / f"{stem}.png").stat().st_size > 1000
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    assert con.execute("SELECT run_id, stride, kind FROM events").fetchall() == [
        ("q_learning-weak_servo-s0", 3, "weak_servo")]
    assert con.execute("SELECT count(*) FROM runs WHERE status = 'complete' AND rrd_path IS NULL").fetchall() == [
        (2,)]
    con.close()
    again = _study(*args)  # the same command: nothing to run, the same cells
    assert again.returncode == 0 and "0 to run" in again.stderr
    assert json.loads(again.stdout.strip().splitlines()[-1])["cells"] == result["cells"]
    other = _study("--seeds", "1", "--algorithms", "q_learning", "--strides", "6", "--out", str(out))
    assert other.returncode == 2 and other.stderr.count("\n") == 1 and "another sweep" in other.stderr
    bad = _study("--algorithms", "sarsa", "--out", str(tmp_path / "x"))
    assert bad.returncode == 2 and "unknown sarsa" in bad.stderr and not (tmp_path / "x").exists()
