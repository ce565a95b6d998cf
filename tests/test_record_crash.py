"""A recording killed with SIGKILL: the database opens, holds whole strides only, and the run reads as interrupted."""

import os
import re
import signal
import subprocess
import sys
import time

import duckdb
import pytest

from biplab.record import DuckDBSink


@pytest.mark.parametrize("jobs", ["1", "0"])  # a session worker beside the recording process; all in one (sweeps)
def test_sigkill_leaves_whole_strides_and_the_next_start_marks_the_run_interrupted(tmp_path, jobs):
    log = tmp_path / "record.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "biplab.record", "--strides", "300", "--no-vision", "--seed",
                                 "4", "--out", str(tmp_path), "--jobs", jobs], stdout=subprocess.DEVNULL, stderr=err)
    db = tmp_path / "biplab.duckdb"
    deadline = time.time() + 300
    while time.time() < deadline and max(map(int, re.findall(r"learn\s+(\d+)/300", log.read_text())), default=0) < 8:
        assert proc.poll() is None, "the recording ended before it could be killed"
        time.sleep(0.05)  # eight strides shown: at least five committed in either layout, the session far from done
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()

    con = duckdb.connect(str(db), read_only=True)
    status = con.execute("SELECT status FROM runs").fetchall()
    per_stride = con.execute("SELECT phase, stride, count(*) FROM episodes GROUP BY ALL").fetchall()
    steps = con.execute("SELECT count(*) FROM steps").fetchall()[0][0]
    iterations = con.execute("SELECT coalesce(sum(iterations), 0) FROM episodes").fetchall()[0][0]
    gait = con.execute("SELECT count(*) FROM gait").fetchall()[0][0]
    con.close()
    assert status == [("running",)]  # nobody could finish it
    assert per_stride and all(n == 6 for _, _, n in per_stride)  # whole strides: six episodes each, nothing partial
    assert steps == iterations and gait == len(per_stride)

    with DuckDBSink(db) as sink:  # the next start owns the lock, so a 'running' run is a dead one
        assert len(sink.orphans) == 1
    con = duckdb.connect(str(db), read_only=True)
    assert con.execute("SELECT status FROM runs").fetchall() == [("interrupted",)]
    con.close()
