"""The Rerun recording read back (rerun-sdk[catalog]) against the DuckDB tables of the same run."""

import json

import duckdb
import numpy as np
import pytest
import rerun as rr

from biplab.record import __main__ as record_cli
from biplab.record import rerun_layout as layout

RUN = "rrd-test"
LEGS, JOINTS = ("left", "right"), ("hip", "knee", "ankle")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rrd")
    assert record_cli.main(["--strides", "2", "--seed", "3", "--out", str(out), "--run-id", RUN]) == 0
    con = duckdb.connect(str(out / "biplab.duckdb"), read_only=True)
    path = out / con.execute("SELECT rrd_path FROM runs WHERE run_id = ?", [RUN]).fetchall()[0][0]
    store = rr.chunk.RrdReader(str(path)).stream().collect()
    yield con, path, store
    con.close()


def _frame(store, entity):
    return store.reader(index="step", contents=entity).to_pandas()


def _values(df, entity, component="Scalars:scalars"):
    return np.array([v[0] for v in df[f"{entity}:{component}"]])


def test_one_file_per_run_with_the_run_id_and_application_id(recorded):
    con, path, _ = recorded
    assert path.name == f"{RUN}.rrd" and path.parent.name == "runs"
    (entry,) = rr.chunk.RrdReader(str(path)).recordings()
    assert entry.recording_id == RUN and entry.application_id == "biplab"
    assert rr.chunk.RrdReader(str(path)).blueprints(), "a default blueprint is in the file"


def test_timelines_and_config_properties(recorded):
    con, _, store = recorded
    names = {str(c).split(":")[-1].rstrip(")") for c in store.schema().index_columns()}
    assert {"step", "sim_time", "stride"} <= names
    props = store.reader(index=None, contents="/__properties/**").to_pandas()
    config = json.loads(con.execute("SELECT config FROM runs").fetchall()[0][0])
    seeds = [v for c in props.columns if c.endswith(":seed") for v in props[c].iloc[0]]
    assert config["seed"] == 3 and 3 in seeds


def test_each_agent_reward_series_has_exactly_its_steps_rows(recorded):
    con, _, store = recorded
    for leg in LEGS:
        for joint in JOINTS:
            path = layout.agent_path(leg, joint, "reward")
            df = _frame(store, path)
            db = con.execute("SELECT step, reward FROM steps WHERE leg = ? AND joint = ? ORDER BY step",
                             [leg, joint]).fetchall()
            assert len(df) == len(db) > 0, (leg, joint)
            assert df.step.tolist() == [s for s, _ in db]  # the same step finds the same tick
            assert np.allclose(_values(df, path), [r for _, r in db])
            q = _frame(store, layout.agent_path(leg, joint, "q"))
            assert len(q) == len(db) and len(q.iloc[0, -1]) > 1  # Q(state, .) of every action


def test_joint_angles_every_step_match_the_steps_table(recorded):
    con, _, store = recorded
    angle = _frame(store, "/joints/left/hip/angle")
    ticks = con.execute("SELECT count(*) FROM steps").fetchall()[0][0]
    assert len(angle) >= ticks // 3  # every control tick, not only the agents' ones
    assert not angle.step.duplicated().any()
    db = dict(con.execute("SELECT step, angle_deg FROM steps WHERE leg = 'left' AND joint = 'hip'").fetchall())
    by_step = dict(zip(angle.step, _values(angle, "/joints/left/hip/angle")))
    assert np.allclose([by_step[s] for s in db], list(db.values()))  # the measured angle after the tick
    for series in layout.JOINT_SERIES:
        assert len(_frame(store, layout.joint_path("right", "ankle_roll", series))) == len(angle)


def test_bodies_move_and_geometry_is_static(recorded):
    _, _, store = recorded
    torso = _frame(store, layout.body_path("torso"))
    xyz = np.array([v[0] for v in torso["/world/bodies/torso:Transform3D:translation"]])
    assert len(xyz) > 100 and 0.5 < xyz[:, 2].mean() < 1.5  # the torso rides above the floor
    assert np.ptp(xyz[:, 0]) + np.ptp(xyz[:, 1]) > 0.05  # and it walks
    geoms = store.reader(index=None, contents="/world/bodies/**").to_pandas()
    assert any("Boxes3D" in c for c in geoms.columns) and any("Capsules3D" in c for c in geoms.columns)


def test_camera_frames_detections_and_events(recorded):
    con, _, store = recorded
    images = _frame(store, layout.CAMERA_IMAGE)
    det_steps = {s for (s,) in con.execute("SELECT DISTINCT step FROM detections").fetchall()}
    assert len(images) > 0 and det_steps <= set(images.step)  # every frame with detections is in the file
    boxes = _frame(store, layout.DETECTIONS)
    n_boxes = sum(len(v) for v in boxes[f"{layout.DETECTIONS}:Boxes2D:half_sizes"] if v is not None)
    assert n_boxes == con.execute("SELECT count(*) FROM detections").fetchall()[0][0]
    events = _frame(store, layout.EVENTS)
    text = " ".join(t for row in events[f"{layout.EVENTS}:TextLog:text"] for t in row)
    assert "learn stride 1" in text and "execute stride 2" in text


def test_resume_sets_a_damaged_recording_aside_and_records_anew(tmp_path):
    from biplab.record.rerun_sink import RerunSink
    from biplab.record.synthetic import synthetic_episode, synthetic_run

    sink = RerunSink(tmp_path)
    run = synthetic_run("cut")
    sink.start_run(run)
    for stride in (1, 2, 3):
        sink.write_episode(synthetic_episode("cut", stride=stride, step0=100 * stride))
    sink.close()
    path = tmp_path / "runs" / "cut.rrd"
    path.write_bytes(path.read_bytes()[:-100])  # a crash in the middle of a write
    with pytest.warns(RuntimeWarning, match="could not be read to its end"):
        sink = RerunSink(tmp_path)
        sink.resume_run(run, [(0, 250)])
    sink.write_episode(synthetic_episode("cut", stride=3, step0=300))
    sink.finish_run("cut", "complete")
    assert (tmp_path / "runs" / "cut.before-resume.rrd").exists()
    assert not (tmp_path / "runs" / "cut.rrd.resuming").exists()
    store = rr.chunk.RrdReader(str(path)).stream().collect()
    assert _frame(store, "/agents/right/hip/reward").step.min() == 300  # the resumed strides, readable
