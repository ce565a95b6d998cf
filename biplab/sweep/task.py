"""One sweep task: a ``python -m biplab.record`` run into its own shard, started fresh or resumed.

The shard of run R is ``DIR/shards/R/``: its database ``biplab.duckdb`` (written by ``python -m biplab.record
--out DIR/shards/R``), the run's config as ``config.toml``, and ``runs``, a link to ``DIR/runs`` so that the
recording lands at ``DIR/runs/R.rrd`` (the ``runs.rrd_path`` the run records, ``runs/R.rrd``, is then right
relative to the merged database too). Its output goes to ``DIR/logs/R.log``.

What the task does depends only on the shard: no shard or no run in it: a fresh run; the run complete: nothing
(the merge may still be due); the run interrupted or failed: ``--resume``. So a task can be run again after any
crash, on any machine that sees ``DIR``. The record process dies with the task's process (PR_SET_PDEATHSIG on
Linux), and its session worker dies with it in turn.
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import duckdb

SHARDS = "shards"
LOGS = "logs"
RUNS = "runs"
SHARD_DB = "biplab.duckdb"  # the name python -m biplab.record gives its database under --out


def shard_dir(out: pathlib.Path, run_id: str) -> pathlib.Path:
    """The shard directory of ``run_id`` under the sweep's directory ``out``."""
    return pathlib.Path(out) / SHARDS / run_id


def shard_status(path: pathlib.Path, run_id: str) -> str | None:
    """The status of ``run_id`` in the shard database at ``path`` (None: no file or no such run). A run left
    'running' by a killed process reads 'running' here; ``python -m biplab.record`` marks it interrupted."""
    if not path.exists():
        return None
    try:
        con = duckdb.connect(str(path), read_only=True)
    except duckdb.Error as exc:
        if "lock" in str(exc).lower():
            return "locked"  # another process (a task of an earlier sweep still running?) has it open
        return None  # a file cut before its first commit: the run never started
    try:
        rows = con.execute("SELECT status FROM runs WHERE run_id = ?", [run_id]).fetchall()
    except duckdb.Error:
        return None
    finally:
        con.close()
    return rows[0][0] if rows else None


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _set_aside(path: pathlib.Path) -> None:
    """Rename a file nothing refers to (a recording of a run whose database row was never committed)."""
    k = 1
    while path.with_name(f"{path.name}.orphan{k}").exists():
        k += 1
    path.rename(path.with_name(f"{path.name}.orphan{k}"))


def run_task(out: str, run_id: str, config_toml: str, rerun: bool, python: str | None = None,
             shared: bool = False) -> dict:
    """Run (or resume, or find complete) the run ``run_id`` in its shard under ``out``; returns a dict with
    run_id, status (the shard's run status afterwards), returncode (None when nothing had to run), action
    (fresh, resume or none), wall_s and log (the log file's path).

    ``shared``: the task shares the cores with other tasks, so it spends as little CPU as it can: its thread pools
    get one thread each, and the run simulates in the record process itself (``--jobs 0``) rather than in a
    session worker beside it (a second interpreter, and every stride pickled across). Alone (``shared`` false) the
    run keeps the layout that finishes it soonest: a worker simulating, llvmpipe rendering on every core, and the
    record process recording on what they leave."""
    out = pathlib.Path(out)
    shard = shard_dir(out, run_id)
    (out / RUNS).mkdir(parents=True, exist_ok=True)
    (out / LOGS).mkdir(parents=True, exist_ok=True)
    shard.mkdir(parents=True, exist_ok=True)
    link = shard / RUNS
    if not link.is_symlink():
        link.symlink_to(pathlib.Path("..", "..", RUNS), target_is_directory=True)
    (shard / "config.toml").write_text(config_toml)
    db = shard / SHARD_DB
    status = shard_status(db, run_id)
    log = out / LOGS / f"{run_id}.log"
    t0 = time.perf_counter()
    if status in ("complete", "locked"):
        return dict(run_id=run_id, status=status, returncode=None, action="none", wall_s=0.0, log=str(log))
    cmd = [python or sys.executable, "-m", "biplab.record", "--out", str(shard)] + (["--jobs", "0"] if shared else [])
    if status is None:
        action = "fresh"
        rrd = out / RUNS / f"{run_id}.rrd"
        if rrd.exists():  # a recording begun before the database committed the run: nothing refers to it
            _set_aside(rrd)
        if db.exists():  # a database file cut before its first commit
            _set_aside(db)
        cmd += ["--config", str(shard / "config.toml"), "--run-id", run_id] + ([] if rerun else ["--no-rerun"])
    else:
        action = "resume"
        cmd += ["--resume", run_id]
    env = dict(os.environ)
    if shared:  # llvmpipe renders on every core by default: beside other tasks that only contends
        for var in ("LP_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # the user's settings win
            env.setdefault(var, "1")
    with open(log, "a") as fh:
        fh.write(f"$ {' '.join(cmd)}\n")
        fh.flush()
        proc = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=fh, stderr=fh, env=env,
                              preexec_fn=_die_with_parent)
    return dict(run_id=run_id, status=shard_status(db, run_id), returncode=proc.returncode, action=action,
                wall_s=time.perf_counter() - t0, log=str(log))
