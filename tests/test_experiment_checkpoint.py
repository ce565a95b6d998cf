"""Session checkpoints hold data only (an .npz of numeric arrays and JSON) and restore bit for bit; a tampered one
is refused with one line, by the library and by ``python -m biplab.record --resume`` (exit 2, nothing lost)."""

import io
import json
import pickle
import subprocess
import sys
import zlib

import duckdb
import numpy as np
import pytest

from biplab.experiment import checkpoint, loop
from biplab.experiment.config import ExperimentConfig
from biplab.record import MemorySink, RunInfo

CONFIG = ExperimentConfig(strides=(2,), seed=5)  # with vision: the goal's memory is part of the state


def _session(sink):
    seq = np.random.SeedSequence(CONFIG.seed).spawn(1)[0]
    return loop.Session(CONFIG, 0, seq, "r", sink)


def _sink():
    sink = MemorySink()
    sink.start_run(RunInfo("r", CONFIG.seed, CONFIG.algorithm, CONFIG.to_dict()))
    return sink


@pytest.fixture(scope="module")
def after_one_stride():
    """(checkpoint bytes after learning stride 1, the rows of the strides after it in one uninterrupted session)"""
    sink = _sink()
    s = _session(sink)
    s.run_stride("learn", 1)
    state = s.checkpoint()
    n = len(sink.frame("steps"))
    for phase, stride in s.strides_left()[:2]:
        s.run_stride(phase, stride)
    return state, sink.frame("steps").iloc[n:].reset_index(drop=True), sink.frame("gait").iloc[1:]


def test_a_checkpoint_is_an_npz_of_numeric_arrays_and_json(after_one_stride):
    state, _, _ = after_one_stride
    with np.load(io.BytesIO(state), allow_pickle=False) as npz:  # no pickled member anywhere
        assert {"mjstate", "state_json"} <= set(npz.files)
        assert all(npz[name].dtype.kind in "biuf" for name in npz.files)
        doc = json.loads(npz["state_json"].tobytes())
    assert doc["format"] == checkpoint.FORMAT and set(doc["session"]) == set(checkpoint.SESSION_STATE)
    assert doc["session"]["agents"]["dict"][0][1]["state_dict"]  # the agents' own state_dict (Q, lookup, rng)


def test_a_restored_session_walks_on_exactly_as_the_uninterrupted_one(after_one_stride):
    state, steps, gait = after_one_stride
    sink = _sink()
    s = _session(sink)
    s.restore(state)
    assert s.strides_left()[0] == ("learn", 2)
    for phase, stride in s.strides_left()[:2]:
        s.run_stride(phase, stride)
    assert sink.frame("steps").equals(steps)
    assert sink.frame("gait").reset_index(drop=True).equals(gait.reset_index(drop=True))


def _tampered(state: bytes, edit) -> bytes:
    with np.load(io.BytesIO(state), allow_pickle=False) as npz:
        files = {name: npz[name] for name in npz.files}
    doc = json.loads(files["state_json"].tobytes())
    edit(doc)
    files["state_json"] = np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **files)
    return buf.getvalue()


class _Payload:
    def __reduce__(self):
        return (print, ("unpickled: code ran",))


def _walker_class(doc, name):
    doc["session"]["walker"]["class"] = name


@pytest.mark.parametrize("make,match,before_resume", [
    (lambda s: pickle.dumps(_Payload()), "BadZipFile", True),
    (lambda s: s[: len(s) // 2], "BadZipFile", True),
    (lambda s: _tampered(s, lambda d: _walker_class(d, "os:system")), "'os:system' is not one of biplab's", True),
    (lambda s: _tampered(s, lambda d: d["session"].pop("agents")), "no agents", True),
    (lambda s: _tampered(s, lambda d: d.update(format=99)), "format 99", True),
    # a biplab class that is not a plain record, where the session has its walker: found when restoring
    (lambda s: _tampered(s, lambda d: _walker_class(d, "biplab.record.sinks:MemorySink")),
     "a biplab.record.sinks:MemorySink where the session has a Walker", False),
])
def test_a_tampered_checkpoint_is_refused(after_one_stride, make, match, before_resume, capsys):
    bad = make(after_one_stride[0])
    if before_resume:  # what python -m biplab.record --resume checks before it starts anything
        with pytest.raises(ValueError, match=match):
            checkpoint.check(bad, 2)
    with pytest.raises(ValueError, match=match):
        _session(_sink()).restore(bad)
    assert "code ran" not in capsys.readouterr().out


def test_resume_of_a_tampered_checkpoint_is_one_line_and_exit_2(tmp_path):
    run = [sys.executable, "-m", "biplab.record", "--out", str(tmp_path), "--no-rerun"]
    r = subprocess.run(run + ["--strides", "1", "--no-vision", "--run-id", "t"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    db = str(tmp_path / "biplab.duckdb")
    con = duckdb.connect(db)
    con.execute("UPDATE runs SET status = 'interrupted'")
    con.execute("UPDATE checkpoints SET state = ?", [zlib.compress(pickle.dumps(_Payload()))])
    before = {t: con.execute(f"SELECT count(*) FROM {t}").fetchall()[0][0] for t in ("steps", "episodes", "gait")}
    con.close()
    r = subprocess.run(run[:-1] + ["--resume", "t"], capture_output=True, text=True)
    assert r.returncode == 2 and "code ran" not in r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "the checkpoint of session 1 is not a biplab checkpoint" in lines[0], r.stderr
    con = duckdb.connect(db, read_only=True)
    assert {t: con.execute(f"SELECT count(*) FROM {t}").fetchall()[0][0] for t in before} == before
    assert con.execute("SELECT status FROM runs").fetchall() == [("interrupted",)]
    con.close()
