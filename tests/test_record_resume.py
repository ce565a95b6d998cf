"""Crash safety end to end: SIGKILL mid-run, the files afterwards, ``--resume``, and ``--jobs 2`` against ``--jobs 1``."""

import os
import signal
import subprocess
import sys
import time

import duckdb
import psutil
import pytest
import rerun as rr

ARGS = ["--strides", "3", "4", "--seed", "2"]
TABLES = {"steps": "", "episodes": "duration_s", "lookup": "", "gait": "", "detections": "", "q_values": ""}


def _record(out, *args, **kw):
    return subprocess.run([sys.executable, "-m", "biplab.record", "--out", str(out), *args], capture_output=True,
                          text=True, **kw)


def _differing_rows(con, table, a, b, drop=""):
    cols = [r[0] for r in con.execute("SELECT column_name FROM duckdb_columns() WHERE table_name = ? "
                                      "AND column_name NOT IN ('run_id', ?)", [table, drop]).fetchall()]
    c = ", ".join(cols)
    q = f"SELECT count(*) FROM (SELECT {c} FROM {table} WHERE run_id = ? EXCEPT ALL SELECT {c} FROM {table} " \
        f"WHERE run_id = ?)"
    return con.execute(q, [a, b]).fetchall()[0][0] + con.execute(q, [b, a]).fetchall()[0][0]


def _alive(proc):
    try:
        return proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _reward_rows(path, leg, joint):
    store = rr.chunk.RrdReader(str(path)).stream().collect()
    return store.reader(index="step", contents=f"/agents/{leg}/{joint}/reward").to_pandas().step.tolist()


def _kill_in_second_session(out, run_id, *args) -> list:
    """Start a run, SIGKILL it once its second session has begun; return its child processes (waited for)."""
    log = out / f"{run_id}.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "biplab.record", "--out", str(out), "--run-id", run_id,
                                 *ARGS, *args], stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.time() + 120
    while "4 strides [" not in log.read_text() and time.time() < deadline:  # the second session has begun
        assert proc.poll() is None, "the recording ended before it could be killed"
        time.sleep(0.05)
    time.sleep(0.3)
    workers = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    return workers


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("resume")
    workers = _kill_in_second_session(out, "killed")
    db = out / "biplab.duckdb"
    con = duckdb.connect(str(db), read_only=True)
    after_kill = dict(
        status=con.execute("SELECT status FROM runs").fetchall(),
        per_stride=con.execute("SELECT n_strides, phase, stride, count(*) FROM episodes GROUP BY ALL").fetchall(),
        steps=con.execute("SELECT leg, joint, step FROM steps").fetchall(),
        iterations=con.execute("SELECT coalesce(sum(iterations), 0) FROM episodes").fetchall()[0][0],
        checkpoints=con.execute("SELECT n_strides, phase, stride FROM checkpoints").fetchall())
    con.close()
    after_kill["workers"] = len(workers)
    after_kill["orphans"] = [w.pid for w in workers if _alive(w)]
    after_kill["rrd"] = {(leg, joint): set(_reward_rows(out / "runs" / "killed.rrd", leg, joint))
                         for leg in ("left", "right") for joint in ("hip", "knee", "ankle")}
    resumed = _record(out, "--resume", "killed", "--jobs", "0")  # killed beside a worker, resumed in one process
    whole = _record(out, "--run-id", "whole", *ARGS)
    jobs = _record(out, "--run-id", "jobs2", "--jobs", "2", *ARGS)
    _kill_in_second_session(out, "killed0", "--jobs", "0")  # in one process, five strides a commit
    resumed0 = _record(out, "--resume", "killed0")  # beside a worker
    return out, after_kill, resumed, whole, jobs, resumed0


def test_a_killed_run_keeps_whole_strides_and_a_readable_recording(runs):
    _, k, *_ = runs
    assert k["status"] == [("running",)]  # nobody could finish it
    assert k["workers"] >= 1 and k["orphans"] == []  # the worker stops once its recording process is gone
    assert k["per_stride"] and all(n == 6 for *_, n in k["per_stride"])  # six episodes a stride, nothing partial
    assert len(k["steps"]) == k["iterations"]
    assert (3, "execute", 3) in k["checkpoints"]  # the first session finished before the kill
    for leg, joint, step in k["steps"]:  # the recording holds every committed step
        assert step in k["rrd"][(leg, joint)]


def test_resume_gives_the_tables_of_an_uninterrupted_run(runs):
    out, _, resumed, whole, *_ = runs
    assert resumed.returncode == 0, resumed.stderr
    assert whole.returncode == 0, whole.stderr
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    try:
        assert dict(con.execute("SELECT run_id, status FROM runs").fetchall())["killed"] == "complete"
        for table, drop in TABLES.items():
            assert _differing_rows(con, table, "killed", "whole", drop) == 0, table
        for leg in ("left", "right"):
            for joint in ("hip", "knee", "ankle"):
                db = [s for (s,) in con.execute("SELECT step FROM steps WHERE run_id = 'killed' AND leg = ? AND "
                                                "joint = ? ORDER BY step", [leg, joint]).fetchall()]
                assert _reward_rows(out / "runs" / "killed.rrd", leg, joint) == db  # no stride twice, none lost
    finally:
        con.close()


def test_a_run_killed_in_one_process_resumes_to_the_tables_of_an_uninterrupted_run(runs):
    out, *_, resumed0 = runs
    assert resumed0.returncode == 0, resumed0.stderr
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    try:
        for table, drop in TABLES.items():
            assert _differing_rows(con, table, "killed0", "whole", drop) == 0, table
        db = [s for (s,) in con.execute("SELECT step FROM steps WHERE run_id = 'killed0' AND leg = 'right' AND "
                                        "joint = 'knee' ORDER BY step").fetchall()]
    finally:
        con.close()
    assert _reward_rows(out / "runs" / "killed0.rrd", "right", "knee") == db  # strides recorded, not committed: gone


def test_jobs_2_gives_the_tables_of_jobs_1(runs):
    out, *_, jobs, _ = runs
    assert jobs.returncode == 0, jobs.stderr
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    try:
        for table, drop in TABLES.items():
            assert con.execute(f"SELECT count(*) FROM {table} WHERE run_id = 'jobs2'").fetchall()[0][0] > 0
            assert _differing_rows(con, table, "jobs2", "whole", drop) == 0, table
    finally:
        con.close()
    steps = _reward_rows(out / "runs" / "jobs2.rrd", "left", "hip")
    assert steps == sorted(steps) and len(steps) == len(set(steps))


def test_resume_of_a_complete_or_unknown_run_is_refused(runs):
    out, *_ = runs
    for run_id, words in (("whole", "is complete"), ("nobody", "no run 'nobody'")):
        r = _record(out, "--resume", run_id)
        assert r.returncode == 2 and words in r.stderr and len(r.stderr.strip().splitlines()) == 1
