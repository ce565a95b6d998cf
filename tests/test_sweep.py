"""biplab.sweep end to end on a tiny sweep: the same tables whichever engine and --jobs, a SIGKILL mid-sweep and the
same command again, recordings under DIR/runs; and the merge on its own (twice adds nothing)."""

import json
import os
import signal
import subprocess
import sys
import time
import tomllib

import duckdb
import psutil
import pytest

from biplab.experiment.config import ExperimentConfig
from biplab.record import DuckDBSink
from biplab.record.schema import DATA_TABLES, TABLES
from biplab.record.synthetic import synthetic_episode, synthetic_run
from biplab.sweep import merge, task
from biplab.sweep.plan import make_plan, parse_seeds, parse_set, toml_text

PLAN = ["--seeds", "0-1", "--algorithms", "q_learning", "--strides", "3", "--no-vision"]
RUN_IDS = ["q_learning-s0", "q_learning-s1"]
# Wall-clock columns (they differ between any two runs); every other column of every table is compared.
WALL_CLOCK = {"runs": {"started_at", "finished_at", "heartbeat_at"}, "episodes": {"duration_s"},
              "checkpoints": {"state"}}


def _sweep(out, *args, **kw):
    return subprocess.run([sys.executable, "-m", "biplab.sweep", *PLAN, "--out", str(out), "--json", *args],
                          capture_output=True, text=True, **kw)


def _differences(a, b) -> dict:
    """Per table: rows of a not in b plus rows of b not in a (EXCEPT ALL both ways), over the non-wall-clock
    columns of the schema."""
    con = duckdb.connect()
    con.execute(f"ATTACH '{a}' AS a (READ_ONLY)")
    con.execute(f"ATTACH '{b}' AS b (READ_ONLY)")
    out = {}
    for name, table in TABLES.items():
        if name == "meta":
            continue
        cols = ", ".join(c for c in table.names if c not in WALL_CLOCK.get(name, ()))
        q = "SELECT count(*) FROM (SELECT {c} FROM {x}.{t} EXCEPT ALL SELECT {c} FROM {y}.{t})"
        out[name] = sum(con.execute(q.format(c=cols, x=x, y=y, t=name)).fetchall()[0][0]
                        for x, y in (("a", "b"), ("b", "a")))
        out[name + "_rows"] = con.execute(f"SELECT count(*) FROM a.{name}").fetchall()[0][0]
    con.close()
    return out


def _assert_same(a, b):
    diff = _differences(a, b)
    assert {k: v for k, v in diff.items() if not k.endswith("_rows") and v} == {}
    for name in ("runs", "episodes", "steps", "lookup", "q_values", "gait"):
        assert diff[name + "_rows"] > 0, name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "jobs1"
    r = _sweep(out, "--jobs", "1")
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_sweep_leaves_one_database_and_the_recordings(reference):
    out, result = reference
    assert result["runs"] == RUN_IDS and result["complete"] == 2 and result["failed"] == 0
    assert result["engine"] == "local" and result["wall_s"] > result["merge_s"] > 0
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    rows = con.execute("SELECT run_id, status, seed, algorithm, rrd_path FROM runs ORDER BY run_id").fetchall()
    con.close()
    assert [r[0] for r in rows] == RUN_IDS and {r[1] for r in rows} == {"complete"}
    assert [(r[2], r[3]) for r in rows] == [(0, "q_learning"), (1, "q_learning")]
    for run_id, *_, rrd in rows:
        assert rrd == f"runs/{run_id}.rrd" and (out / rrd).stat().st_size > 0  # right relative to the database
    assert list((out / "shards").iterdir()) == []  # merged shards are gone
    again = _sweep(out, "--jobs", "1")  # nothing left to do: every run is skipped, nothing added
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout.strip().splitlines()[-1])["skipped"] == 2


@pytest.mark.slow
def test_jobs_2_and_ray_give_the_tables_of_jobs_1(reference, tmp_path):
    ref, _ = reference
    r = _sweep(tmp_path / "jobs2", "--jobs", "2")
    assert r.returncode == 0, r.stderr
    _assert_same(ref / "biplab.duckdb", tmp_path / "jobs2" / "biplab.duckdb")
    pytest.importorskip("ray")  # a test dependency ([test] extra): skipped only where Ray is not installed
    r = _sweep(tmp_path / "ray", "--engine", "ray", "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["engine"] == "ray"
    _assert_same(ref / "biplab.duckdb", tmp_path / "ray" / "biplab.duckdb")


def _alive(proc):
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.slow
def test_a_sweep_killed_mid_run_and_run_again_equals_an_uninterrupted_one(reference, tmp_path):
    ref, _ = reference
    out = tmp_path / "killed"
    log = tmp_path / "sweep.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "biplab.sweep", *PLAN, "--out", str(out), "--jobs", "1"],
                                stdout=subprocess.DEVNULL, stderr=err)
    second = out / "logs" / f"{RUN_IDS[1]}.log"
    deadline = time.time() + 180
    while time.time() < deadline:  # the first run merged, the second one walking its execution strides
        assert proc.poll() is None, log.read_text()
        if "[1/2]" in log.read_text() and second.exists() and "execute" in second.read_text():
            break
        time.sleep(0.05)
    children = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(c) for c in children):
        time.sleep(0.1)
    assert children and not [c.pid for c in children if _alive(c)]  # the record processes died with the sweep
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    assert con.execute("SELECT run_id FROM runs").fetchall() == [(RUN_IDS[0],)]
    con.close()
    assert task.shard_status(task.shard_dir(out, RUN_IDS[1]) / task.SHARD_DB, RUN_IDS[1]) == "running"
    r = _sweep(out, "--jobs", "1")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["skipped"] == 1 and result["complete"] == 2
    assert f"{RUN_IDS[1]}: complete (resumed" in r.stderr
    _assert_same(ref / "biplab.duckdb", out / "biplab.duckdb")


def _synthetic_shard(out, run_id):
    path = task.shard_dir(out, run_id) / task.SHARD_DB
    path.parent.mkdir(parents=True)
    with DuckDBSink(path) as sink:
        sink.start_run(synthetic_run(run_id))
        for stride in (1, 2):
            sink.write_episode(synthetic_episode(run_id, stride=stride, step0=100 * stride, with_stride_rows=True,
                                                 seed=stride))
        sink.finish_run(run_id, "complete")
    return path


def _counts(con, run_id):
    return {n: con.execute(f"SELECT count(*) FROM {n} WHERE run_id = ?", [run_id]).fetchall()[0][0]
            for n in DATA_TABLES}


def test_merging_a_shard_twice_adds_nothing_and_copies_every_table(tmp_path):
    plan = make_plan([0], None, [1], None, {})
    shard = _synthetic_shard(tmp_path, "r1")
    src = duckdb.connect(str(shard), read_only=True)
    want = _counts(src, "r1")
    src.close()
    db = merge.SweepDB(tmp_path, plan.sweep_key)
    try:
        assert db.merge("r1") is True
        assert _counts(db.con, "r1") == want and want["steps"] == 40 and want["gait"] == 2
        assert db.merge("r1") is False  # keyed by run id: the second merge copies nothing
        assert _counts(db.con, "r1") == want
        db.drop_shard("r1")
        assert not shard.parent.exists()
    finally:
        db.close()


def test_a_database_of_another_sweep_or_of_plain_runs_is_refused(tmp_path):
    a, b = make_plan([0], None, [1], None, {}), make_plan([0], None, [2], None, {})
    merge.SweepDB(tmp_path, a.sweep_key).close()
    with pytest.raises(merge.SweepMismatchError, match="strides"):
        merge.SweepDB(tmp_path, b.sweep_key)
    merge.SweepDB(tmp_path, a.sweep_key).close()  # the same sweep again is welcome
    # A sweep begun before a field existed (its key lacks it) is the same sweep where the field's default is what
    # runs before it had (joint_action_deg: {}), and another where it is not (epsilon_decay_strides: 0 then, 25 now).
    for field, same in (("joint_action_deg", True), ("epsilon_decay_strides", False)):
        old = tmp_path / field
        old.mkdir()
        older = json.loads(a.sweep_key)
        del older[field]
        merge.SweepDB(old, json.dumps(older, sort_keys=True)).close()
        if same:
            merge.SweepDB(old, a.sweep_key).close()
        else:
            with pytest.raises(merge.SweepMismatchError, match="epsilon_decay_strides None there, 25 here"):
                merge.SweepDB(old, a.sweep_key)
    plain = tmp_path / "plain"
    plain.mkdir()
    with DuckDBSink(plain / "biplab.duckdb") as sink:
        sink.start_run(synthetic_run("x"))
        sink.finish_run("x", "complete")
    with pytest.raises(merge.SweepMismatchError, match="not made by a sweep"):
        merge.SweepDB(plain, a.sweep_key)


def test_seed_ranges_and_set_values():
    assert parse_seeds(["0-3,7", "9", "2"]) == [0, 1, 2, 3, 7, 9]
    for bad in ("9-0", "a", "-1", "1-", ""):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds([bad])
    assert parse_set(["epsilon=0.8", "vision=false", "strides=[2, 3]", "reward_form=signed"]) == {
        "epsilon": 0.8, "vision": False, "strides": [2, 3], "reward_form": "signed"}
    plan = make_plan([0, 1], ["q_learning"], None, None, parse_set(["epsilon=0.8"]))
    assert [t.run_id for t in plan.tasks] == ["q_learning-s0", "q_learning-s1"]
    assert plan.tasks[1].config["epsilon"] == 0.8 and plan.tasks[1].config["seed"] == 1
    with pytest.raises(ValueError, match="unknown key"):
        make_plan([0], None, None, None, {"epsilonn": 0.8})


def test_a_runs_config_file_spells_a_table_as_toml_and_reads_back_the_same():
    # joint_action_deg is a table: JSON's {"ankle": 4.0} is not TOML; the file a run reads must parse to the config.
    plan = make_plan([0], None, None, None, parse_set(["joint_action_deg={ankle = 4.0, knee = 4.0}"]))
    (t,) = plan.tasks
    text = toml_text(t.config)
    assert 'joint_action_deg = {"ankle" = 4.0, "knee" = 4.0}' in text.splitlines()
    assert tomllib.loads(text) == t.config
    assert ExperimentConfig.from_mapping(tomllib.loads(text)).joint_action_deg == {"ankle": 4.0, "knee": 4.0}


def test_cost_scales_the_measured_runs(reference):
    from biplab.sweep import cost

    out, _ = reference
    m = cost.measure(out / "biplab.duckdb")
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    steps = con.execute("SELECT count(*) FROM steps").fetchall()[0][0]
    walls = [w for (w,) in con.execute("SELECT epoch(finished_at) - epoch(started_at) FROM runs").fetchall()]
    con.close()
    rrd = sum((out / "runs" / f"{r}.rrd").stat().st_size for r in RUN_IDS)
    assert m["runs"] == 2 and m["rows_per_run"]["steps"] == steps / 2 and m["rrd_bytes_per_run"] == rrd / 2
    assert m["run_wall_s"] == pytest.approx(sum(walls) / 2)
    s = cost.scale(m, 1000)
    assert s["rows"] == pytest.approx(1000 * m["total_rows_per_run"]) and s["rrd_gb"] == pytest.approx(rrd / 2e6)
    assert s["run_hours"] == pytest.approx(1000 * m["run_wall_s"] / 3600)


@pytest.mark.slow
def test_the_bench_runs_both_sweeps_and_prints_the_ratio_and_the_merge_share():
    r = subprocess.run([sys.executable, "-m", "biplab.sweep.bench", "--seeds", "0", "--strides", "1", "--no-vision",
                        "--no-rerun", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["runs_per_sweep"] == 1 and result["ratio_jobs2_over_jobs1"] > 0
    assert 0 < result["merge_share_jobs1"] < 1 and 0 < result["merge_share_jobs2"] < 1
    assert 0 < result["cpu_s_per_run_jobs1"] and 0 < result["cpu_s_per_run_jobs2"]
    assert result["ratio_ceiling_2_idle_cores"] == pytest.approx(
        2 * result["wall_s_per_run_jobs1"] / result["cpu_s_per_run_jobs2"])
