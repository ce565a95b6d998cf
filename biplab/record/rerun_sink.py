"""RerunSink: every control step of a run to one Rerun recording, ``DIR/runs/<run_id>.rrd``.

Recording id = run id, application id ``biplab``, the resolved config as recording properties, and the default
blueprint of ``rerun_layout``. Static data (the bodies' geoms, series styles) is logged once per run; every stride
arrives as one batch and goes out column-wise (``send_columns``, one call per entity and stride; ``rr.log`` only for
the few camera frames), followed by a flush: a killed process leaves a file readable up to the last flushed stride.

The file is written without Rerun's footer (a manifest of every chunk, kept in memory until the file closes: about
0.3 MB a stride here, which would make memory grow with the run's length); readers and the viewer read such a file
as a stream, exactly as they read one cut short by a crash. ``rerun rrd optimize IN -o OUT`` compacts a finished
recording and writes it with a footer.

The experiment's records reach this sink before DuckDB commits them (``FanOutSink`` order), so after a crash the
recording holds every committed stride and possibly the one in flight; ``resume_run`` copies the old recording into
the new file without the strides DuckDB did not commit.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import tempfile
import warnings
from typing import Iterable

import numpy as np
import pyarrow as pa

from biplab.record import rerun_layout as layout
from biplab.record.batch import EpisodeBatch, Rows, RunInfo, check_final_status
from biplab.record.schema import JOINTS, LEGS
from biplab.record.sinks import BaseSink, RecordError, RunExistsError
from biplab.record.trace import (GEOM_BOX, GEOM_CAPSULE, GEOM_CYLINDER, GEOM_ELLIPSOID, GEOM_PLANE, GEOM_SPHERE,
                                 Scene, StrideTrace)

FLOOR_HALF_SIZE_M = 10.0  # an infinite MuJoCo plane is drawn as a 20 m square


class RerunSink(BaseSink):
    """Writes each run to ``out_dir/runs/<run_id>.rrd``; needs per-tick traces (``wants_trace``)."""

    wants_trace = True

    def __init__(self, out_dir: str | os.PathLike, jpeg_quality: int = 80):
        super().__init__()
        import rerun as rr  # heavy: imported only when a recording is made

        self._rr = rr
        self.out_dir = pathlib.Path(out_dir)
        self.jpeg_quality = int(jpeg_quality)
        self._recs: dict[str, object] = {}
        self._scenes: dict[str, Scene] = {}
        self._pinhole_logged: set = set()  # recording streams whose (static) pinhole is logged
        self._last: dict[str, tuple[int, float, int]] = {}  # the last tick written per run (for the end event)
        self.paths: dict[str, pathlib.Path] = {}
        _check_writable_dir(self.out_dir / layout.RUNS_DIR)

    # --- lifecycle --------------------------------------------------------------------------------------------
    def _open(self, run: RunInfo, path: pathlib.Path):
        rr = self._rr
        rec = rr.RecordingStream(layout.APPLICATION_ID, recording_id=run.run_id)
        rec.save(str(path), default_blueprint=layout.blueprint(), write_footer=False)  # see the module doc
        return rec

    def start_run(self, run: RunInfo) -> None:
        """Create the run's recording file and log its properties; an existing file raises RunExistsError."""
        path = layout.rrd_path(self.out_dir, run.run_id)
        if path.exists():
            raise RunExistsError(f"a recording of run {run.run_id!r} exists already at {path}")
        rec = self._open(run, path)
        self._register(run, rec, path)
        rr = self._rr
        rec.send_recording_name(run.run_id)
        rec.send_property("run", rr.AnyValues(run_id=run.run_id, seed=run.seed, algorithm=run.algorithm,
                                              biplab_version=run.biplab_version,
                                              started_at=run.started_at.isoformat()))
        rec.send_property("config", rr.AnyValues(**_property_values(run.config)))
        rec.log(layout.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._event(rec, 0, 0.0, 0, f"run {run.run_id} started (seed {run.seed}, {run.algorithm})")
        rec.flush()

    def resume_run(self, run: RunInfo, committed: Iterable[tuple[int, int]]) -> None:
        """Reopen a run's recording to continue it: keep its static data and every temporal chunk whose first
        ``step`` lies in one of the ``committed`` inclusive step ranges (the strides DuckDB holds); drop the rest."""
        path = layout.rrd_path(self.out_dir, run.run_id)
        ranges = [(int(lo), int(hi)) for lo, hi in committed]
        tmp = path.with_name(path.name + ".resuming")
        rec = self._open(run, tmp)
        try:
            if path.exists():
                old = self._rr.chunk.RrdReader(str(path)).stream()
                rec.send_chunks(c for c in old if _keep_chunk(c, ranges))
        except (RuntimeError, OSError, ValueError) as exc:  # cut mid-message by the crash: keep it aside, go on
            rec.disconnect()
            tmp.unlink(missing_ok=True)
            kept = path.with_name(f"{run.run_id}.before-resume.rrd")
            os.replace(path, kept)
            warnings.warn(f"{path} could not be read to its end ({exc}); it is kept as {kept} (open both in the "
                          f"viewer: they are one recording) and the resumed run is recorded anew", RuntimeWarning)
            rec = self._open(run, tmp)
        rec.flush()
        os.replace(tmp, path)  # the open stream follows the file: from here on the run's path holds both
        self._register(run, rec, path)
        self._event(rec, max((hi for lo, hi in ranges if hi >= lo), default=0), 0.0, 0, f"run {run.run_id} resumed")
        rec.flush()

    def _register(self, run: RunInfo, rec, path: pathlib.Path) -> None:
        self._recs[run.run_id] = rec
        self.paths[run.run_id] = path
        self._status[run.run_id] = "running"

    def finish_run(self, run_id: str, status: str) -> None:
        """Log the run's end, flush and close the file (its footer is written)."""
        check_final_status(status)
        self._require_running(run_id)
        rec = self._recs.pop(run_id)
        self._status[run_id] = status
        step, sim_time, stride_index = self._last.pop(run_id, (0, 0.0, 0))
        self._event(rec, step, sim_time, stride_index, f"run {run_id} {status}")
        rec.flush()
        rec.disconnect()

    def close(self) -> None:
        """Close every recording still open (their runs stay unfinished in the file's log)."""
        for rec in self._recs.values():
            rec.flush()
            rec.disconnect()
        self._recs.clear()

    # --- data -------------------------------------------------------------------------------------------------
    def write_scene(self, run_id: str, scene: Scene) -> None:
        """Log the bodies' geoms and the series styles once (static)."""
        self._require_running(run_id)
        rr, rec = self._rr, self._recs[run_id]
        self._scenes[run_id] = scene
        for geom in scene.geoms:
            body = scene.bodies[0] if geom.kind == GEOM_PLANE else geom.body
            rec.log(layout.FLOOR if geom.kind == GEOM_PLANE else layout.geom_path(body, geom.name),
                    _shape(rr, geom), static=True)
        for leg, name in scene.joints:
            for series, width in zip(layout.JOINT_SERIES, (2.0, 1.0, 1.0)):
                rec.log(layout.joint_path(leg, name, series), rr.SeriesLines(names=f"{name} {series}",
                                                                            widths=width), static=True)
        for leg in LEGS:
            for joint in JOINTS:
                rec.log(layout.agent_path(leg, joint, "reward"), rr.SeriesLines(names="reward"), static=True)
                rec.log(layout.agent_path(leg, joint, "random"), rr.SeriesPoints(names="random value",
                                                                                 marker_sizes=2.0), static=True)
                rec.log(layout.agent_path(leg, joint, "explored"), rr.SeriesPoints(names="explored",
                                                                                   marker_sizes=2.0), static=True)
        rec.log(layout.ZMP, rr.Points3D.from_fields(radii=[0.012], colors=[[230, 60, 60]]), static=True)
        rec.log(layout.COM, rr.Points3D.from_fields(radii=[0.015], colors=[[60, 60, 230]]), static=True)
        rec.flush()

    def write_episode(self, batch: EpisodeBatch) -> None:
        """Log a stride: its trace (if any) and every agent's iterations from its steps rows; then flush."""
        self._require_running(batch.run_id)
        rec = self._recs[batch.run_id]
        steps = batch.tables()["steps"]
        trace = batch.trace
        if trace is not None:
            if batch.run_id not in self._scenes:
                raise RecordError(f"run {batch.run_id!r}: write_scene must come before traced batches")
            self._log_trace(rec, trace, self._scenes[batch.run_id])
        self._log_agents(rec, steps, trace)
        if trace is not None and len(trace.step):
            self._last[batch.run_id] = (int(trace.step[-1]), float(trace.sim_time_s[-1]), trace.stride_index)
        rec.flush()

    def write_lookup(self, run_id: str, rows: Rows) -> None:
        """Lookup tables live in DuckDB only."""
        self._require_running(run_id)

    def _indexes(self, step, sim_time, stride_index):
        rr = self._rr
        step = np.asarray(step, dtype=np.int64)
        return [rr.TimeColumn("step", sequence=step),
                rr.TimeColumn("sim_time", duration=np.asarray(sim_time, dtype=np.float64)),
                rr.TimeColumn("stride", sequence=np.full(len(step), stride_index, dtype=np.int64))]

    def _log_trace(self, rec, tr: StrideTrace, scene: Scene) -> None:
        """Every per-tick entity of the stride in one Arrow batch (one call; Rerun splits it per entity)."""
        rr = self._rr
        if len(tr.step):
            cols = _Columns(tr.step, tr.sim_time_s, tr.stride_index)
            xyzw = tr.body_quat[..., [1, 2, 3, 0]]
            for b, body in enumerate(scene.bodies):
                if b == 0:
                    continue  # the world body does not move
                path = layout.body_path(body)
                cols.add(path, "Transform3D", "translation", "Translation3D", _vectors(tr.body_pos[:, b]))
                cols.add(path, "Transform3D", "quaternion", "RotationQuat", _vectors(xyzw[:, b]))
            for j, (leg, name) in enumerate(scene.joints):
                for series, values in zip(layout.JOINT_SERIES,
                                          (tr.joint_angle_deg, tr.joint_command_deg, tr.joint_goal_deg)):
                    cols.add(layout.joint_path(leg, name, series), "Scalars", "scalars", "Scalar",
                             _scalars(values[:, j]))
            ok = np.isfinite(tr.zmp).all(axis=1)
            zmp = np.column_stack([tr.zmp, np.zeros(len(tr.zmp))])
            cols.add(layout.ZMP, "Points3D", "positions", "Position3D", _vectors(zmp, ok, clear=True))
            cols.add(layout.COM, "Points3D", "positions", "Position3D", _vectors(tr.com))
            cols.add(layout.SUPPORT, "LineStrips3D", "strips", "LineStrip3D", _strips(tr.support))
            rec.send_record_batch(cols.batch())
        if tr.frames:
            self._log_frames(rec, tr.frames, tr.stride_index)
        if tr.events:
            ev = tr.events
            rec.send_columns(layout.EVENTS, indexes=self._indexes([e.step for e in ev], [e.sim_time_s for e in ev],
                                                                  tr.stride_index),
                             columns=rr.TextLog.columns(text=[e.text for e in ev], level=[e.level for e in ev]))

    def _log_frames(self, rec, frames: list, stride_index: int) -> None:
        """The stride's camera frames in columns: pose, JPEG image and labelled boxes (an empty row clears them)."""
        from PIL import Image  # rerun's own JPEG encoder; imported where frames are written

        rr = self._rr
        idx = self._indexes([f.step for f in frames], [f.sim_time_s for f in frames], stride_index)
        if rec not in self._pinhole_logged:
            f = frames[0]
            h, w = f.rgb.shape[:2]
            rec.log(layout.CAMERA, rr.Pinhole(focal_length=list(f.focal_px), principal_point=list(f.principal_px),
                                              width=w, height=h, camera_xyz=rr.ViewCoordinates.RUB,
                                              image_plane_distance=0.25), static=True)
            self._pinhole_logged.add(rec)
        rec.send_columns(layout.CAMERA, indexes=idx, columns=rr.Transform3D.columns(
            translation=np.array([f.position for f in frames]), mat3x3=np.array([f.rotation for f in frames])))
        blobs = []
        for f in frames:
            buf = io.BytesIO()
            Image.fromarray(f.rgb).save(buf, format="JPEG", quality=self.jpeg_quality)
            blobs.append(buf.getvalue())
        rec.send_columns(layout.CAMERA_IMAGE, indexes=idx, columns=rr.EncodedImage.columns(
            blob=blobs, media_type=["image/jpeg"] * len(frames)))
        boxes = np.array([d.bbox for f in frames for d in f.detections], dtype=float).reshape(-1, 4)
        labels = [f"{d.label} {d.range_m:.2f} m" for f in frames for d in f.detections]
        rec.send_columns(layout.DETECTIONS, indexes=idx, columns=rr.Boxes2D.columns(
            centers=(boxes[:, :2] + boxes[:, 2:]) / 2, half_sizes=(boxes[:, 2:] - boxes[:, :2]) / 2,
            labels=labels).partition([len(f.detections) for f in frames]))

    def _log_agents(self, rec, steps, tr: StrideTrace | None) -> None:
        """Each agent's iterations (its rows of ``steps``) in one Arrow batch: a row per steps row, each agent's
        columns empty where another agent acted."""
        if steps.num_rows == 0:
            return
        legs = np.asarray(steps.column("leg").to_pylist())
        joints = np.asarray(steps.column("joint").to_pylist())
        reward = steps.column("reward").to_numpy()
        random = steps.column("random_value").to_numpy(zero_copy_only=False).astype(float)  # nulls -> NaN
        explored = steps.column("explored").to_numpy(zero_copy_only=False).astype(float)
        stride_index = tr.stride_index if tr is not None else int(steps.column("stride")[0].as_py())
        cols = _Columns(steps.column("step").to_numpy(), steps.column("sim_time_s").to_numpy(), stride_index)
        for leg in LEGS:
            for joint in JOINTS:
                m = (legs == leg) & (joints == joint)
                if not m.any():
                    continue
                for series, values in (("reward", reward), ("random", random), ("explored", explored)):
                    cols.add(layout.agent_path(leg, joint, series), "Scalars", "scalars", "Scalar",
                             _scalars(values, m))
                if tr is not None:
                    cols.add(layout.agent_path(leg, joint, "q"), "Scalars", "scalars", "Scalar",
                             _scalars(tr.step_q, m))
        rec.send_record_batch(cols.batch())

    def _event(self, rec, step: int, sim_time: float, stride_index: int, text: str) -> None:
        """A run-level event (start, resume, end) on its own entity."""
        rr = self._rr
        rec.send_columns(layout.RUN_EVENTS, indexes=self._indexes([step], [sim_time], stride_index),
                         columns=rr.TextLog.columns(text=[text], level=["INFO"]))


class _Columns:
    """One Arrow record batch of many entities on the three timelines (Rerun's column metadata set by hand)."""

    def __init__(self, step, sim_time_s, stride_index: int):
        step = np.asarray(step, dtype=np.int64)
        nanos = np.round(np.asarray(sim_time_s, dtype=np.float64) * 1e9).astype(np.int64)
        self.fields = [_index_field("step", pa.int64()), _index_field("sim_time", pa.duration("ns")),
                       _index_field("stride", pa.int64())]
        self.arrays = [pa.array(step), pa.array(nanos, type=pa.duration("ns")),
                       pa.array(np.full(len(step), stride_index, dtype=np.int64))]

    def add(self, entity: str, archetype: str, field: str, component_type: str, array: pa.Array) -> None:
        """Add one component column of ``entity`` (a list per row; a null row logs nothing there)."""
        component = f"{archetype}:{field}"
        self.fields.append(pa.field(f"{entity}:{component}", array.type, metadata={
            b"rerun:kind": b"data", b"rerun:entity_path": entity.encode(),
            b"rerun:archetype": f"rerun.archetypes.{archetype}".encode(), b"rerun:component": component.encode(),
            b"rerun:component_type": f"rerun.components.{component_type}".encode()}))
        self.arrays.append(array)

    def batch(self) -> pa.RecordBatch:
        """The record batch."""
        return pa.RecordBatch.from_arrays(self.arrays, schema=pa.schema(self.fields))


def _index_field(name: str, typ) -> pa.Field:
    return pa.field(name, typ, nullable=False, metadata={b"rerun:kind": b"index",
                                                        b"rerun:index_name": name.encode()})


def _lists(values: pa.Array, lengths: np.ndarray, valid: np.ndarray | None) -> pa.Array:
    offsets = pa.array(np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32))
    return pa.ListArray.from_arrays(offsets, values, mask=None if valid is None else pa.array(~valid))


def _vectors(x: np.ndarray, valid: np.ndarray | None = None, clear: bool = False) -> pa.Array:
    """(T, k) floats -> one k-vector (float32) per row; rows where ``valid`` is False are null (nothing logged
    there), or with ``clear`` empty (the view shows nothing there, e.g. no ZMP without contact)."""
    x = np.asarray(x, dtype=np.float32)
    rows = x if valid is None else x[valid]
    lengths = np.ones(len(x), dtype=np.int64) if valid is None else valid.astype(np.int64)
    return _lists(pa.FixedSizeListArray.from_arrays(pa.array(rows.ravel()), x.shape[1]), lengths,
                  None if clear else valid)


def _scalars(x: np.ndarray, valid: np.ndarray | None = None) -> pa.Array:
    """(T,) or (T, k) floats -> a list of 1 or k float64 per row; rows where ``valid`` is False are null."""
    x = np.asarray(x, dtype=np.float64)
    x2 = x.reshape(len(x), -1)
    rows = x2 if valid is None else x2[valid]
    per = np.full(len(x), x2.shape[1], dtype=np.int64)
    if valid is not None:
        per = per * valid
    return _lists(pa.array(rows.ravel()), per, valid)


def _strips(polygons: list) -> pa.Array:
    """Support polygons (k, 2 each) -> one closed floor strip per row; none (an empty row) without contact."""
    valid = np.array([len(p) > 0 for p in polygons], dtype=bool)
    closed = [np.vstack([p, p[:1]]) for p in polygons if len(p)]
    pts = np.concatenate(closed) if closed else np.zeros((0, 2))
    pts3 = np.column_stack([pts, np.zeros(len(pts))]).astype(np.float32)
    strip = _lists(pa.FixedSizeListArray.from_arrays(pa.array(pts3.ravel()), 3),
                   np.array([len(c) for c in closed], dtype=np.int64), None)
    return _lists(strip, valid.astype(np.int64), None)


def _check_writable_dir(path: pathlib.Path) -> None:
    """Create ``path`` if needed and prove it writable; RecordError names the problem."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".biplab-probe-"):
            pass
    except OSError as exc:
        raise RecordError(f"cannot write recordings in {path}: {exc.strerror or exc}") from exc


def _property_values(config) -> dict:
    """Recording properties from a config mapping: scalars and flat lists as they are, anything else as JSON."""
    out = {}
    for key, value in dict(config).items():
        if isinstance(value, (bool, int, float, str)):
            out[key] = value
        elif isinstance(value, (list, tuple)) and all(isinstance(v, (int, float, str)) for v in value) and value:
            out[key] = list(value)
        else:
            out[key] = json.dumps(value, sort_keys=True)
    return out


def _keep_chunk(chunk, ranges: list[tuple[int, int]]) -> bool:
    if chunk.is_static or "step" not in chunk.timeline_names or chunk.entity_path == layout.RUN_EVENTS:
        return True
    steps = chunk.to_record_batch().column("step")
    first = min(s for s in steps.to_pylist() if s is not None)
    return any(lo <= first <= hi for lo, hi in ranges)


def _shape(rr, g):
    """A Rerun archetype drawing one geom in its body's frame."""
    color = [[int(round(255 * c)) for c in g.rgba]]
    quat = [rr.Quaternion(xyzw=[g.quat[1], g.quat[2], g.quat[3], g.quat[0]])]
    if g.kind == GEOM_PLANE:
        hx = g.size[0] or FLOOR_HALF_SIZE_M
        hy = g.size[1] or FLOOR_HALF_SIZE_M
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.0005]], centers=[[g.pos[0], g.pos[1], g.pos[2] - 0.0005]],
                          colors=color, fill_mode="solid")
    if g.kind == GEOM_BOX:
        return rr.Boxes3D(half_sizes=[g.size], centers=[g.pos], quaternions=quat, colors=color, fill_mode="solid")
    if g.kind == GEOM_SPHERE:
        r = g.size[0]
        return rr.Ellipsoids3D(half_sizes=[[r, r, r]], centers=[g.pos], colors=color, fill_mode="solid")
    if g.kind == GEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[g.size], centers=[g.pos], quaternions=quat, colors=color,
                               fill_mode="solid")
    if g.kind == GEOM_CAPSULE:  # MuJoCo: centred, along its z; Rerun: from the origin along +z
        radius, half = g.size[0], g.size[1]
        axis = _rotate(g.quat, (0.0, 0.0, 1.0))
        start = [p - half * a for p, a in zip(g.pos, axis)]
        return rr.Capsules3D(lengths=[2 * half], radii=[radius], translations=[start], quaternions=quat,
                             colors=color)
    if g.kind == GEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * g.size[1]], radii=[g.size[0]], centers=[g.pos], quaternions=quat,
                              colors=color, fill_mode="solid")
    raise RecordError(f"geom {g.name!r}: MuJoCo geom type {g.kind} has no Rerun shape here")


def _rotate(q, v):
    """Rotate vector v by unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return r @ np.asarray(v, dtype=float)


__all__ = ["RerunSink"]
