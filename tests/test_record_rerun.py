"""The Rerun recording read back (rerun-sdk[catalog]) against the DuckDB tables of the same run."""

import json
import subprocess
import sys

import duckdb
import numpy as np
import pytest
import rerun as rr

from biplab.record import __main__ as record_cli
from biplab.record import rerun_layout as layout

RUN = "rrd-test"
LEGS, JOINTS = ("left", "right"), ("hip", "knee", "ankle")


def _sdk_types() -> dict:
    """The Arrow type of every component the SDK's own archetypes build, by component name."""
    quat = [rr.Quaternion(xyzw=[0, 0, 0, 1])]
    archetypes = [
        rr.Points3D(positions=[[0, 0, 0]], radii=[0.1], colors=[[1, 2, 3]]),
        rr.LineStrips3D(strips=[[[0, 0, 0], [1, 1, 1]]], radii=[0.1], colors=[[1, 2, 3]]),
        rr.Transform3D(translation=[0, 0, 0], quaternion=quat[0]), rr.Transform3D(mat3x3=np.eye(3)),
        rr.Scalars([1.0]), rr.SeriesLines(names=["a"], colors=[[1, 2, 3]], widths=[1.0]),
        rr.SeriesPoints(names=["a"], colors=[[1, 2, 3]], markers=["circle"], marker_sizes=[1.0]),
        rr.Boxes3D(half_sizes=[[1, 1, 1]], centers=[[0, 0, 0]], quaternions=quat, colors=[[1, 2, 3]],
                   fill_mode="solid"),
        rr.Capsules3D(lengths=[1.0], radii=[1.0], translations=[[0, 0, 0]], quaternions=quat, colors=[[1, 2, 3]]),
        rr.Ellipsoids3D(half_sizes=[[1, 1, 1]], centers=[[0, 0, 0]], quaternions=quat, colors=[[1, 2, 3]],
                        fill_mode="solid"),
        rr.Cylinders3D(lengths=[1.0], radii=[1.0], centers=[[0, 0, 0]], quaternions=quat, colors=[[1, 2, 3]],
                       fill_mode="solid"),
        rr.Pinhole(focal_length=[1.0, 1.0], principal_point=[1.0, 1.0], width=2, height=2,
                   camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.25),
        rr.VideoStream(codec=rr.VideoCodec.AV1, sample=b"\x12\x00", is_keyframe=True),
        rr.Boxes2D(centers=[[0, 0]], half_sizes=[[1, 1]], labels=["a"]),
        rr.TextLog("a", level="INFO"), rr.ViewCoordinates.RIGHT_HAND_Z_UP,
        rr.TextDocument("a", media_type=rr.MediaType.MARKDOWN),
    ]
    return {b.component_descriptor().component: b.as_arrow_array().type
            for a in archetypes for b in a.as_component_batches()}


def test_every_component_has_the_arrow_type_of_the_sdks_own_archetype(recorded):
    """The viewer draws nothing for a component whose Arrow type differs from the SDK's, even by an inner field's
    nullability: every component column the recording holds is compared with the type the SDK builds."""
    _, path, _ = recorded
    sdk, seen = _sdk_types(), set()
    scalar = sdk["Scalars:scalars"]
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if chunk.entity_path.startswith("/__properties"):
            continue  # recording properties: shown in the recording's info, not drawn
        batch = chunk.to_record_batch()
        for field in batch.schema:
            meta = field.metadata or {}
            if meta.get(b"rerun:kind") != b"data":
                continue
            component, inner = meta[b"rerun:component"].decode(), field.type.value_type
            seen.add(component)
            if component == layout.JOINT_COMPONENT:  # plotted through its fields, as Scalars:scalars
                assert all(f.type == scalar for f in inner), (chunk.entity_path, inner)
            else:
                assert component in sdk, f"{chunk.entity_path}: {component} has no reference in this test"
                assert inner == sdk[component], (chunk.entity_path, component, inner, sdk[component])
    assert {"Points3D:positions", "LineStrips3D:strips", "Transform3D:translation", "Scalars:scalars",
            "Capsules3D:translations", "VideoStream:sample", layout.JOINT_COMPONENT} <= seen


def test_a_complete_run_passes_rerun_rrd_verify(recorded):
    _, path, _ = recorded
    out = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(path)], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr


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
            episodes = con.execute("SELECT count(*) FROM episodes WHERE leg = ? AND joint = ?",
                                   [leg, joint]).fetchall()[0][0]
            assert len(q) == len(db) + episodes  # and a NaN row after each episode (test_q_lines_break...)
            assert len(q[f"{layout.agent_path(leg, joint, 'q')}:Scalars:scalars"].iloc[0]) > 1  # every action


def _joints(store):
    df = _frame(store, layout.JOINTS_ENTITY)
    rows = [cell[0] for cell in df[f"{layout.JOINTS_ENTITY}:{layout.JOINT_COMPONENT}"]]
    return df.step.to_numpy(), rows


def test_joint_angles_every_step_match_the_steps_table(recorded):
    con, _, store = recorded
    step, rows = _joints(store)
    ticks = con.execute("SELECT count(*) FROM steps").fetchall()[0][0]
    assert len(step) >= ticks // 3 and len(set(step)) == len(step)  # every control tick, once
    fields = {layout.joint_field(leg, joint, series) for leg in LEGS for joint in layout.JOINT_NAMES
              for series in layout.JOINT_SERIES}
    assert set(rows[0]) == fields  # 2 legs x 6 joints x (angle, commanded, goal)
    for leg in LEGS:
        for joint in JOINTS:
            db = con.execute("SELECT step, angle_deg, goal_deg FROM steps WHERE leg = ? AND joint = ?",
                             [leg, joint]).fetchall()
            at = dict(zip(step, rows))
            assert np.allclose([at[s][layout.joint_field(leg, joint, "angle")] for s, _, _ in db],
                               [a for _, a, _ in db])  # the measured angle after the tick
            assert np.allclose([at[s][layout.joint_field(leg, joint, "goal")] for s, _, _ in db],
                               [g for _, _, g in db])  # the episode's goal while it runs


def _blueprint_values(path):
    """Every component value of the file's default blueprint, as (entity, component, value) with the value's
    instances (a component's row is a list of them)."""
    reader = rr.chunk.RrdReader(str(path))
    out = []
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for field, column in zip(batch.schema, batch.columns):
            meta = field.metadata or {}
            if meta.get(b"rerun:kind") == b"data":
                out += [(chunk.entity_path, meta[b"rerun:component"].decode(), v) for row in column.to_pylist()
                        for v in row or []]
    return out


def test_every_joint_plot_reads_fields_the_recording_has(recorded):
    """Each joint's plot maps its six series (both legs' angle, commanded, goal) onto fields of the joints
    struct; a selector naming a missing field would draw nothing."""
    _, path, store = recorded
    _, rows = _joints(store)
    maps = [m for _, component, m in _blueprint_values(path) if component == "VisualizerInstruction:component_map"]
    assert {m["source_component"] for m in maps} == {layout.JOINT_COMPONENT}
    assert all(m["target"] == "Scalars:scalars" for m in maps)
    picked = [m["selector"].lstrip(".") for m in maps]
    assert len(picked) == len(set(picked)) and set(picked) == set(rows[0])  # each field drawn once; none missing


def test_the_default_blueprint_opens_on_step_and_follows_the_torso(recorded):
    _, path, _ = recorded
    values = _blueprint_values(path)
    assert ("/time_panel", "TimePanelBlueprint:timeline", "step") in values
    tracked = [v for _, c, v in values if c == "EyeControls3D:tracking_entity"]
    assert tracked == [layout.body_path(layout.TRACKED_BODY)]


def test_the_event_log_shows_the_stride_its_level_and_its_text(recorded):
    """The log's one time column is the stride, whose values stay short (the step's 8-digit ticks were cut)."""
    _, path, _ = recorded
    values = _blueprint_values(path)
    assert [v for _, c, v in values if c == "TextLogColumns:timeline_columns"] == [{"visible": True,
                                                                                   "timeline": "stride"}]
    assert len([v for _, c, v in values if c == "TextLogColumns:text_log_columns"]) == 2  # level and body


def test_q_lines_break_after_each_episode(recorded):
    """One NaN row on the tick after an agent's episode, so the viewer does not draw Q across the gap."""
    con, _, store = recorded
    for leg in LEGS:
        for joint in JOINTS:
            q = _frame(store, layout.agent_path(leg, joint, "q"))
            values = np.array([np.asarray(v, dtype=float) for v in q[f"{layout.agent_path(leg, joint, 'q')}:"
                                                                        f"Scalars:scalars"]])
            last = [s for (s,) in con.execute("SELECT max(step) FROM steps WHERE leg = ? AND joint = ? "
                                              "GROUP BY phase, stride", [leg, joint]).fetchall()]
            gaps = q.step[np.isnan(values).all(axis=1)].tolist()
            assert sorted(gaps) == sorted(s + 1 for s in last)
            assert np.isfinite(values[~np.isnan(values).all(axis=1)]).all()


def test_bodies_move_and_geometry_is_static(recorded):
    _, _, store = recorded
    torso = _frame(store, layout.body_path("torso"))
    xyz = np.array([v[0] for v in torso["/world/bodies/torso:Transform3D:translation"]])
    assert len(xyz) > 100 and 0.5 < xyz[:, 2].mean() < 1.5  # the torso rides above the floor
    assert np.ptp(xyz[:, 0]) + np.ptp(xyz[:, 1]) > 0.05  # and it walks
    limbs = _frame(store, layout.LIMBS)
    assert len(limbs) == len(torso)  # the legs move every tick too
    assert all(len(v) == 4 for v in limbs[f"{layout.LIMBS}:Capsules3D:translations"])  # thighs and shanks
    assert all(len(v) == 2 for v in limbs[f"{layout.LIMBS}:Boxes3D:centers"])  # feet
    geoms = store.reader(index=None, contents="/world/**").to_pandas()
    assert any("Boxes3D" in c for c in geoms.columns) and any("Capsules3D:lengths" in c for c in geoms.columns)
    cube = _frame(store, layout.body_path("red_cube"))
    assert 0 < len(cube) < len(torso) // 10  # an object is posed when it moves (and first), not every tick


def test_camera_frames_detections_and_events(recorded):
    con, _, store = recorded
    images = _frame(store, layout.CAMERA_IMAGE)
    det_steps = {s for (s,) in con.execute("SELECT DISTINCT step FROM detections").fetchall()}
    assert len(images) > 0 and det_steps <= set(images.step)  # every frame with detections is in the file
    import av  # the samples are an AV1 stream that decodes, frame for frame, from its first keyframe

    samples = [bytes(np.asarray(v[0], dtype=np.uint8)) for v in images[f"{layout.CAMERA_IMAGE}:VideoStream:sample"]]
    assert images[f"{layout.CAMERA_IMAGE}:VideoStream:is_keyframe"].iloc[0][0]
    decoder = av.CodecContext.create("libdav1d", "r")
    pictures = [f.to_ndarray(format="rgb24") for s in samples for f in decoder.decode(av.Packet(s))]
    pictures += [f.to_ndarray(format="rgb24") for f in decoder.decode(None)]
    assert len(pictures) == len(samples) and pictures[0].shape == (240, 320, 3)
    assert all(20 < p.mean() < 235 for p in pictures)  # a lit scene, neither blank nor saturated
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


def test_a_pose_is_logged_at_the_ticks_where_it_changes():
    import numpy as np

    from biplab.record.rerun_sink import _changed_rows

    rows = np.array([[0, 0], [0, 0], [1, 0], [1, 0], [np.nan, 0], [np.nan, 0]], dtype=float)
    assert _changed_rows(rows, np.array([0.0, 0.0])).tolist() == [2, 4, 5]  # NaN is never the same pose
    assert _changed_rows(rows, None).tolist() == [0, 2, 4, 5]  # nothing logged before: the first row too
    assert _changed_rows(rows[:2], np.array([0.0, 1.0])).tolist() == [0]


def test_the_support_polygon_is_logged_at_the_ticks_where_it_changes_to_the_millimetre():
    import numpy as np

    from biplab.record.rerun_sink import _closed_strip, _support_changes

    square = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.05], [0.0, 0.05]])
    support = [square, square + 0.0004,  # jitter under half a millimetre: the same polygon
               square + 0.002, np.zeros((0, 2)), np.zeros((0, 2)),  # moved 2 mm; no contact twice
               square[:3] + 0.002, np.array([[-0.0001, 0.0], [0.1, 0.0], [0.1, 0.05]])]  # a vertex fewer; -0.0
    polygons, rows = _support_changes(support, None)
    assert rows.tolist() == [0, 2, 3, 5, 6]
    assert polygons[1].tolist() == square.tolist() and polygons[6][0].tolist() == [0.0, 0.0]
    assert str(polygons[6][0, 0]) == "0.0"  # not -0.0: equal polygons have equal bytes
    _, rows = _support_changes(support[1:3], polygons[0])  # the first compared with the last one logged
    assert rows.tolist() == [1]
    strip = _closed_strip(square)
    assert strip.shape == (5, 3) and strip[4].tolist() == [0.0, 0.0, 0.0] and strip[2].tolist() == [0.1, 0.05, 0.0]


def test_compaction_merges_each_sessions_ticks_apart(tmp_path):
    """Two sessions' strides interleaved in the stream (as ``--jobs 2`` writes them): after compaction every chunk
    holds one session's ticks (a chunk of both has its ticks out of row order, and Rerun then skips the video's
    keyframe batching, with a warning), and every row is still there."""
    from biplab.record.rerun_sink import RerunSink

    block = 10_000_000  # biplab.experiment.loop.STEP_BLOCK: session i numbers its ticks from i * block
    sink, path = RerunSink(tmp_path), tmp_path / "two.rrd"
    rec = sink._open("two", path)
    for stride in range(20):
        for session in (0, 1):
            steps = session * block + stride * 10 + np.arange(10)
            rec.send_columns("/x", indexes=[rr.TimeColumn("step", sequence=steps)],
                             columns=rr.Scalars.columns(scalars=steps.astype(float)))
    rec.flush()
    rec.disconnect()
    sink._compact("two", path)
    rows = []
    for chunk in rr.chunk.RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path == "/x":
            steps = chunk.to_record_batch().column("step").to_pylist()
            assert len({s // block for s in steps}) == 1
            rows += steps
    assert sorted(rows) == sorted(s * block + k for s in (0, 1) for k in range(200))


def test_the_plots_draw_no_legend_over_their_data_and_the_key_says_what_the_colours_mean(recorded):
    _, path, store = recorded
    values = _blueprint_values(path)
    legends = [v for _, c, v in values if c == "PlotLegend:visible"]
    assert legends and not any(legends)  # every plot's legend is off
    views = {}
    for entity, component, value in values:
        views.setdefault(entity, {})[component] = value
    (shown,) = [v for v in views.values() if v.get("ViewBlueprint:class_identifier") == "TextDocument"]
    assert shown["ViewBlueprint:space_origin"] == layout.KEY  # a view shows the key
    key = store.reader(index=None, contents=layout.KEY).to_pandas()
    (text,) = [v for col in key.columns if col.endswith("TextDocument:text") for v in key[col]]
    assert "blue" in str(text) and "orange" in str(text)
    assert layout.LEG_COLORS["left"][2] > layout.LEG_COLORS["left"][0]  # "blue" is the left leg's colour
    assert layout.LEG_COLORS["right"][0] > layout.LEG_COLORS["right"][2]  # and "orange" the right's
