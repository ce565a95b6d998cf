"""RerunSink: every control step of a run to one Rerun recording, ``DIR/runs/<run_id>.rrd``.

Recording id = run id, application id ``biplab``, the resolved config as recording properties, and the default
blueprint of ``rerun_layout``. Static data (the geoms, series styles) is logged once per run; every stride arrives as
one batch and goes out column-wise (``send_columns``, one call per entity and stride, the SDK building every Arrow
type), followed by a flush: a killed process leaves a file readable up to the last flushed stride. Few, wide
entities: one row a tick for all joints (a struct), one for all leg geoms (world-frame instances), and an arena
object's pose only when it moves.

While the run goes on, the file is written without Rerun's footer (a manifest of every chunk, kept in memory until
the file closes, which would make memory grow with the run's length); readers and the viewer read such a file as a
stream, exactly as they read one cut short by a crash. When the run completes, ``finish_run`` compacts the file
(chunks merged across strides) and rewrites it with a footer: smaller, faster to open, and what ``rerun rrd verify``
accepts. An interrupted or failed run keeps its stride-by-stride stream for ``resume_run``.

The experiment's records reach this sink before DuckDB commits them (``FanOutSink`` order), so after a crash the
recording holds every committed stride and possibly the one in flight; ``resume_run`` copies the old recording into
the new file without the strides DuckDB did not commit.
"""

from __future__ import annotations

import dataclasses
import fractions
import functools
import json
import os
import pathlib
import tempfile
import warnings
from typing import Iterable

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from biplab.record import rerun_layout as layout
from biplab.record.batch import EpisodeBatch, Rows, RunInfo, check_final_status
from biplab.record.schema import JOINTS, LEGS
from biplab.record.sinks import BaseSink, RecordError, RunExistsError
from biplab.record.trace import (GEOM_BOX, GEOM_CAPSULE, GEOM_CYLINDER, GEOM_ELLIPSOID, GEOM_PLANE, GEOM_SPHERE,
                                 Scene, StrideTrace)

# The floor is drawn as a 6 m square under the arena (the 3D view's grid goes on beyond it): the whole 60 m plane of
# the MJCF would make the scene's bounds, and so the tracking eye's distance, ten times the arena's.
FLOOR_HALF_SIZE_M = 3.0
FLOOR_COLOR = (92, 98, 110)  # the floor's checker texture, as one grey that shows against the 3D view's background


class RerunSink(BaseSink):
    """Writes each run to ``out_dir/runs/<run_id>.rrd``; needs per-tick traces (``wants_trace``)."""

    wants_trace = True

    def __init__(self, out_dir: str | os.PathLike):
        super().__init__()
        import rerun as rr  # heavy: imported only when a recording is made

        self._rr = rr
        self.out_dir = pathlib.Path(out_dir)
        self._recs: dict[str, object] = {}
        self._blueprint = None
        self._scenes: dict[str, Scene] = {}
        self._pinhole_logged: set = set()  # recording streams whose (static) pinhole is logged
        self._q_styled: set = set()  # runs whose Q series styles are logged
        self._limbs: dict[str, _Limbs] = {}  # per run: the geoms drawn as instances of layout.LIMBS
        self._logged: dict[tuple, dict] = {}  # per (run, session): what was logged last of the on-change entities
        self._last: dict[str, tuple[int, float, int]] = {}  # the last tick written per run (for the end event)
        self.paths: dict[str, pathlib.Path] = {}
        _check_writable_dir(self.out_dir / layout.RUNS_DIR)

    # --- lifecycle --------------------------------------------------------------------------------------------
    def _open(self, run_id: str, path: pathlib.Path, footer: bool = False):
        rr = self._rr
        rec = rr.RecordingStream(layout.APPLICATION_ID, recording_id=run_id)
        if self._blueprint is None:
            self._blueprint = layout.blueprint()  # built once per sink: it has a visualizer per joint series
        rec.save(str(path), default_blueprint=self._blueprint, write_footer=footer)  # see the module doc
        return rec

    def start_run(self, run: RunInfo) -> None:
        """Create the run's recording file and log its properties; an existing file raises RunExistsError."""
        path = layout.rrd_path(self.out_dir, run.run_id)
        if path.exists():
            raise RunExistsError(f"a recording of run {run.run_id!r} exists already at {path}")
        rec = self._open(run.run_id, path)
        self._register(run, rec, path)
        rr = self._rr
        rec.send_recording_name(run.run_id)
        rec.send_property("run", rr.AnyValues(run_id=run.run_id, seed=run.seed, algorithm=run.algorithm,
                                              biplab_version=run.biplab_version,
                                              started_at=run.started_at.isoformat()))
        rec.send_property("config", rr.AnyValues(**_property_values(run.config)))
        rec.log(layout.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(layout.KEY, rr.TextDocument(layout.KEY_MARKDOWN, media_type=rr.MediaType.MARKDOWN), static=True)
        self._event(rec, 0, 0.0, 0, f"run {run.run_id} started (seed {run.seed}, {run.algorithm})")
        rec.flush()

    def resume_run(self, run: RunInfo, committed: Iterable[tuple[int, int]]) -> None:
        """Reopen a run's recording to continue it: keep its static data and every temporal chunk whose first
        ``step`` lies in one of the ``committed`` inclusive step ranges (the strides DuckDB holds); drop the rest."""
        path = layout.rrd_path(self.out_dir, run.run_id)
        ranges = [(int(lo), int(hi)) for lo, hi in committed]
        tmp = path.with_name(path.name + ".resuming")
        rec = self._open(run.run_id, tmp)
        try:
            if path.exists():
                old = _footerless_stream(self._rr, path)
                rec.send_chunks(c for c in old if _keep_chunk(c, ranges))
        except (RuntimeError, OSError, ValueError) as exc:  # cut mid-message by the crash: keep it aside, go on
            rec.disconnect()
            tmp.unlink(missing_ok=True)
            kept = path.with_name(f"{run.run_id}.before-resume.rrd")
            os.replace(path, kept)
            warnings.warn(f"{path} could not be read to its end ({exc}); it is kept as {kept} (open both in the "
                          f"viewer: they are one recording) and the resumed run is recorded anew", RuntimeWarning)
            rec = self._open(run.run_id, tmp)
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
        """Log the run's end, flush and close the file; a complete run's file is then compacted (see the module
        doc). An interrupted or failed run's stays as it was streamed, stride by stride, for ``resume_run``."""
        check_final_status(status)
        self._require_running(run_id)
        rec = self._recs.pop(run_id)
        self._status[run_id] = status
        step, sim_time, stride_index = self._last.pop(run_id, (0, 0.0, 0))
        self._close_videos(run_id)
        self._event(rec, step, sim_time, stride_index, f"run {run_id} {status}")
        rec.flush()
        rec.disconnect()
        if status == "complete":
            self._compact(run_id, self.paths[run_id])

    COMPACT_WINDOW_BYTES = 64 << 20  # chunks merged a window of this much Arrow data at a time

    def _compact(self, run_id: str, path: pathlib.Path) -> None:
        """Rewrite a finished recording with its chunks merged across strides (Rerun's LIVE profile) and with a
        footer: a fraction of the size, faster to open, and what ``rerun rrd verify`` accepts. The stream is read
        in windows of ``COMPACT_WINDOW_BYTES`` (strides arrive in time order), each merged and written before the
        next is read, so memory stays bounded however long the run (the whole recording at once grew a 100-stride
        session's peak memory to 1.28x a 25-stride one's). The streamed file is replaced only once the compacted
        one is whole."""
        rr = self._rr
        tmp = path.with_name(path.name + ".compacting")
        rec = self._open(run_id, tmp, footer=True)
        window, size, statics = [], 0, []
        for chunk in _footerless_stream(rr, path):
            window.append(chunk)
            size += chunk.to_record_batch().nbytes
            if size >= self.COMPACT_WINDOW_BYTES:
                self._send_merged(rec, window, statics)
                window, size = [], 0
        self._send_merged(rec, window, statics)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)

    def _send_merged(self, rec, chunks: list, statics: list) -> None:
        """Merge ``chunks`` (Rerun's LIVE profile), each session's apart (``_sessions``), and send them to ``rec``.
        ``statics``, the static chunks of the windows before, joins every merge (the optimiser reads the video's
        codec there) and is sent once, with its own window."""
        rr = self._rr

        def merged(group):
            return rr.chunk.LazyChunkStream.from_iter(group).collect(optimize=rr.chunk.OptimizationProfile.LIVE)

        new = [c for c in chunks if c.is_static]
        statics.extend(new)
        if new:
            rec.send_chunks(merged(new).stream())
        for group in _sessions([c for c in chunks if not c.is_static]):
            rec.send_chunks(merged(statics + group).stream().filter(is_static=False))
        rec.flush()  # the sink writes on a thread of its own: drain it before the next window is read

    def _close_videos(self, run_id: str | None = None) -> None:
        for (run, _), logged in self._logged.items():
            if run_id in (None, run) and "video" in logged:
                logged.pop("video").close()

    def close(self) -> None:
        """Close every recording still open (their runs stay unfinished in the file's log)."""
        self._close_videos()
        for rec in self._recs.values():
            rec.flush()
            rec.disconnect()
        self._recs.clear()

    # --- data -------------------------------------------------------------------------------------------------
    def write_scene(self, run_id: str, scene: Scene) -> None:
        """Log the bodies' geoms and the series styles once (static)."""
        self._require_running(run_id)
        unplotted = sorted({name for _, name in scene.joints} - set(layout.JOINT_NAMES))
        if unplotted:
            raise RecordError(f"joints {unplotted} have no plot in the Rerun layout (rerun_layout.JOINT_NAMES)")
        rr, rec = self._rr, self._recs[run_id]
        self._scenes[run_id] = scene
        limbs = self._limbs[run_id] = _Limbs.of(scene)
        for geom in scene.geoms:
            if scene.bodies.index(geom.body) in limbs.bodies:
                continue
            body = scene.bodies[0] if geom.kind == GEOM_PLANE else geom.body
            rec.log(layout.FLOOR if geom.kind == GEOM_PLANE else layout.geom_path(body, geom.name),
                    _shape(rr, geom), static=True)
        for archetype in limbs.static(rr):
            rec.log(layout.LIMBS, archetype, static=True)
        for leg in LEGS:
            color = layout.LEG_COLORS[leg]
            for joint in JOINTS:
                path = functools.partial(layout.agent_path, leg, joint)
                rec.log(path("reward"), rr.SeriesPoints(names=f"{leg} reward", colors=[color], markers="circle",
                                                        marker_sizes=3.0), static=True)
                rec.log(path("random"), rr.SeriesPoints(names=f"{leg} random value", colors=[layout.lighter(color)],
                                                        markers="diamond", marker_sizes=2.0), static=True)
                rec.log(path("explored"), rr.SeriesPoints(names=f"{leg} explored", colors=[layout.lighter(color, 0.7)],
                                                          markers="cross", marker_sizes=3.0), static=True)
        rec.log(layout.ZMP, rr.Points3D.from_fields(radii=[0.02], colors=[[230, 60, 60]]), static=True)
        rec.log(layout.COM, rr.Points3D.from_fields(radii=[0.025], colors=[[60, 120, 255]]), static=True)
        rec.log(layout.SUPPORT, rr.LineStrips3D.from_fields(radii=[0.006], colors=[[250, 210, 60]]), static=True)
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
            session = (batch.run_id, int(steps.column("n_strides")[0].as_py()) if steps.num_rows else None)
            self._log_q_style(rec, batch.run_id, trace)
            self._log_trace(rec, trace, self._scenes[batch.run_id], self._limbs[batch.run_id],
                            self._logged.setdefault(session, {}))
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

    def _log_trace(self, rec, tr: StrideTrace, scene: Scene, limbs: "_Limbs", last: dict) -> None:
        """Every per-tick entity of the stride, one ``send_columns`` call each (the SDK builds the Arrow types).
        A body's pose and the support polygon are logged at the ticks where they change (``last``: what the
        session logged last), so the arena's objects cost a row only when they move; the viewer draws the latest
        value, which is the same picture."""
        rr = self._rr
        if len(tr.step):
            every = self._indexes(tr.step, tr.sim_time_s, tr.stride_index)

            def at(rows: np.ndarray):
                return self._indexes(tr.step[rows], tr.sim_time_s[rows], tr.stride_index)

            rec.send_columns(layout.LIMBS, indexes=every, columns=limbs.columns(rr, tr.body_pos, tr.body_quat))
            pose = np.concatenate([tr.body_pos, tr.body_quat[..., [1, 2, 3, 0]]], axis=2)  # (T, B, xyz + xyzw)
            for b, body in enumerate(scene.bodies[1:], start=1):  # the world body does not move
                if b in limbs.bodies:
                    continue
                p = pose[:, b]
                moved = _changed_rows(p, last.get(body))
                last[body] = p[-1]
                if len(moved):
                    rec.send_columns(layout.body_path(body), indexes=at(moved), columns=rr.Transform3D.columns(
                        translation=p[moved, :3], quaternion=p[moved, 3:]))
            fields = {layout.joint_field(leg, name, series): pa.array(values[:, j], type=pa.float64())
                      for j, (leg, name) in enumerate(scene.joints)
                      for series, values in zip(layout.JOINT_SERIES, (tr.joint_angle_deg, tr.joint_command_deg,
                                                                      tr.joint_goal_deg))}
            rec.send_columns(layout.JOINTS_ENTITY, indexes=every, columns=rr.DynamicArchetype.columns(
                archetype=layout.JOINT_ARCHETYPE, components={
                    layout.JOINT_FIELD: pa.StructArray.from_arrays(list(fields.values()), names=list(fields))}))
            ok = np.isfinite(tr.zmp).all(axis=1)  # no ZMP without foot contact: an empty row draws nothing
            zmp = np.column_stack([tr.zmp[ok], np.zeros(ok.sum())])
            rec.send_columns(layout.ZMP, indexes=every,
                             columns=rr.Points3D.columns(positions=zmp).partition(ok.astype(np.int32)))
            rec.send_columns(layout.COM, indexes=every, columns=rr.Points3D.columns(positions=tr.com))
            polygons, rows = _support_changes(tr.support, last.get("support"))
            last["support"] = polygons[-1]
            if len(rows):  # a closed strip on the floor per row, none (an empty row) without contact
                rec.send_columns(layout.SUPPORT, indexes=at(rows), columns=rr.LineStrips3D.columns(
                    strips=[_closed_strip(polygons[i]) for i in rows if len(polygons[i])]).partition(
                    [int(len(polygons[i]) > 0) for i in rows]))
        if tr.frames:
            self._log_frames(rec, tr.frames, tr.stride_index, last.setdefault("video", _Video()))
        if tr.events:
            ev = tr.events
            rec.send_columns(layout.EVENTS, indexes=self._indexes([e.step for e in ev], [e.sim_time_s for e in ev],
                                                                  tr.stride_index),
                             columns=rr.TextLog.columns(text=[e.text for e in ev], level=[e.level for e in ev]))

    def _log_frames(self, rec, frames: list, stride_index: int, video: "_Video") -> None:
        """The stride's camera frames in columns: pose, the AV1 samples and labelled boxes (an empty row clears
        them). The video is on the ``step`` timeline only: a stream decodes in time order, and ``sim_time``
        restarts with every session."""
        rr = self._rr
        idx = self._indexes([f.step for f in frames], [f.sim_time_s for f in frames], stride_index)
        if rec not in self._pinhole_logged:
            f = frames[0]
            h, w = f.rgb.shape[:2]
            rec.log(layout.CAMERA, rr.Pinhole(focal_length=list(f.focal_px), principal_point=list(f.principal_px),
                                              width=w, height=h, camera_xyz=rr.ViewCoordinates.RUB,
                                              image_plane_distance=0.25), static=True)
            rec.log(layout.CAMERA_IMAGE, rr.VideoStream(codec=rr.VideoCodec.AV1), static=True)
            self._pinhole_logged.add(rec)
        rec.send_columns(layout.CAMERA, indexes=idx, columns=rr.Transform3D.columns(
            translation=np.array([f.position for f in frames]), mat3x3=np.array([f.rotation for f in frames])))
        samples, keys = video.encode([f.rgb for f in frames])
        for f, sample, key in zip(frames, samples, keys):  # a frame or a few a stride: one row each, the keyframe
            rec.set_time("step", sequence=f.step)  # marker on the keyframes only (Rerun reads it as sparse)
            rec.log(layout.CAMERA_IMAGE, rr.VideoStream.from_fields(sample=sample, is_keyframe=True if key else None))
        rec.reset_time()
        boxes = np.array([d.bbox for f in frames for d in f.detections], dtype=float).reshape(-1, 4)
        labels = [f"{d.label} {d.range_m:.2f} m" for f in frames for d in f.detections]
        rec.send_columns(layout.DETECTIONS, indexes=idx, columns=rr.Boxes2D.columns(
            centers=(boxes[:, :2] + boxes[:, 2:]) / 2, half_sizes=(boxes[:, 2:] - boxes[:, :2]) / 2,
            labels=labels).partition([len(f.detections) for f in frames]))

    def _log_agents(self, rec, steps, tr: StrideTrace | None) -> None:
        """Each agent's iterations (its rows of ``steps``), one entity per signal. The Q lines end with a NaN row
        on the tick after the episode's last, so that the viewer does not join one episode to the next."""
        if steps.num_rows == 0:
            return
        rr = self._rr
        legs = np.asarray(steps.column("leg").to_pylist())
        joints = np.asarray(steps.column("joint").to_pylist())
        step = steps.column("step").to_numpy()
        sim_time = steps.column("sim_time_s").to_numpy()
        signals = {"reward": steps.column("reward").to_numpy(),
                   "random": steps.column("random_value").to_numpy(zero_copy_only=False).astype(float),  # None: NaN
                   "explored": steps.column("explored").to_numpy(zero_copy_only=False).astype(float)}
        stride_index = tr.stride_index if tr is not None else int(steps.column("stride")[0].as_py())
        for leg in LEGS:
            for joint in JOINTS:
                m = np.flatnonzero((legs == leg) & (joints == joint))
                if not len(m):
                    continue
                idx = self._indexes(step[m], sim_time[m], stride_index)
                for series, values in signals.items():
                    rec.send_columns(layout.agent_path(leg, joint, series), indexes=idx,
                                     columns=rr.Scalars.columns(scalars=values[m]))
                if tr is not None and tr.step_q.size:
                    q = np.vstack([tr.step_q[m], np.full(tr.step_q.shape[1], np.nan)])
                    after = self._indexes(np.append(step[m], step[m[-1]] + 1), np.append(sim_time[m], sim_time[m[-1]]),
                                          stride_index)
                    rec.send_columns(layout.agent_path(leg, joint, "q"), indexes=after, columns=rr.Scalars.columns(
                        scalars=q.ravel()).partition(np.full(len(q), q.shape[1])))

    def _log_q_style(self, rec, run_id: str, tr: StrideTrace) -> None:
        """The Q lines' names and colours, once per run (the number of actions comes with the first trace)."""
        if run_id in self._q_styled or not tr.step_q.size:
            return
        rr = self._rr
        n = tr.step_q.shape[1]
        for leg in LEGS:
            for joint in JOINTS:
                shades = [layout.lighter(layout.LEG_COLORS[leg], 0.6 * a / max(n - 1, 1)) for a in range(n)]
                rec.log(layout.agent_path(leg, joint, "q"), rr.SeriesLines(
                    names=[f"{leg} Q(s, a{a})" for a in range(n)], widths=1.5, colors=shades), static=True)
        self._q_styled.add(run_id)

    def _event(self, rec, step: int, sim_time: float, stride_index: int, text: str) -> None:
        """A run-level event (start, resume, end) on its own entity."""
        rr = self._rr
        rec.send_columns(layout.RUN_EVENTS, indexes=self._indexes([step], [sim_time], stride_index),
                         columns=rr.TextLog.columns(text=[text], level=["INFO"]))


class _Video:
    """A session's torso-camera frames as AV1 (SVT-AV1 through PyAV): low delay, so that every frame's sample
    comes out with the frame and its stride holds it whole, and no frame depends on a later one (Rerun's video
    streams take no B-frames); a keyframe first and every ``KEYINT`` frames. About a tenth of the JPEG frames' size
    on these scenes; Rerun's viewers decode AV1 themselves."""

    KEYINT = 40  # frames between keyframes: a few strides' frames (one a planned step), 20 s at 2 Hz
    CRF = 35
    # SVT-AV1's level of parallelism: one thread. A low-delay stream of small frames leaves its thread pool little
    # to share, and the pool's threads cost CPU the simulation could use; the samples are the same bytes either way
    # (tests/test_rerun_sink.py).
    THREADS = 1

    def __init__(self):
        self._ctx = None
        self._pts = 0

    def encode(self, images: list) -> tuple[list[bytes], list[bool]]:
        """One AV1 sample per image (H, W, 3 uint8), and whether each is a keyframe."""
        import av

        if self._ctx is None:
            os.environ.setdefault("SVT_LOG", "1")  # the encoder's errors only, not its banner on every session
            h, w = images[0].shape[:2]
            ctx = av.CodecContext.create("libsvtav1", "w")
            ctx.width, ctx.height, ctx.pix_fmt = w, h, "yuv420p"
            ctx.time_base, ctx.framerate = fractions.Fraction(1, 2), 2
            ctx.max_b_frames = 0
            ctx.options = {"preset": "10", "crf": str(self.CRF),
                           "svtav1-params": f"pred-struct=1:keyint={self.KEYINT}:lookahead=0:hierarchical-levels=0:"
                                            f"lp={self.THREADS}"}
            self._ctx = ctx
        samples, keys = [], []
        for image in images:
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
            frame.pts = self._pts
            self._pts += 1
            packets = self._ctx.encode(frame)
            if len(packets) != 1:
                raise RecordError(f"the AV1 encoder returned {len(packets)} samples for one frame (expected one)")
            samples.append(bytes(packets[0]))
            keys.append(bool(packets[0].is_keyframe))
        return samples, keys

    def close(self) -> None:
        """End the stream (a low-delay encoder holds no frame back: nothing is left to write)."""
        if self._ctx is not None:
            self._ctx.encode(None)
            self._ctx = None


@dataclasses.dataclass(frozen=True)
class _Limbs:
    """The geoms of every body below the tracked one (the legs and feet), drawn as the instances of one entity
    posed in the world frame: one row a tick for the whole leg chain instead of one transform per body."""

    bodies: frozenset  # body ids drawn here
    # per Rerun archetype: the geoms' body ids (n,), anchors in their body's frame (n, 3), rotations (n, 4) w x y z,
    # and the geoms themselves (for the static sizes and colours)
    groups: dict

    @classmethod
    def of(cls, scene: Scene) -> "_Limbs":
        """The limbs of ``scene``: none without parents or without the tracked body."""
        if not scene.parents or layout.TRACKED_BODY not in scene.bodies:
            return cls(frozenset(), {})
        root = scene.bodies.index(layout.TRACKED_BODY)

        def below(b: int) -> bool:
            while b != scene.parents[b]:
                b = scene.parents[b]
                if b == root:
                    return True
            return False

        bodies = frozenset(b for b in range(len(scene.bodies)) if below(b))
        groups: dict[str, list] = {}
        for g in scene.geoms:
            b = scene.bodies.index(g.body)
            if b in bodies:
                anchor = np.asarray(g.pos, dtype=float)
                if g.kind == GEOM_CAPSULE:  # MuJoCo: centred along its z; Rerun: from the origin along +z
                    anchor = anchor - g.size[1] * _rotate(g.quat, (0.0, 0.0, 1.0))
                groups.setdefault(_ARCHETYPE[g.kind], []).append((b, anchor, g))
        return cls(bodies, {k: (np.array([b for b, _, _ in v]), np.array([a for _, a, _ in v]),
                                np.array([g.quat for _, _, g in v], dtype=float), [g for _, _, g in v])
                            for k, v in groups.items()})

    def static(self, rr) -> list:
        """The sizes and colours of every instance (static)."""
        out = []
        for kind, (_, _, _, geoms) in self.groups.items():
            color = [[int(round(255 * c)) for c in g.rgba] for g in geoms]
            if kind == "Capsules3D":
                out.append(rr.Capsules3D.from_fields(lengths=[2 * g.size[1] for g in geoms],
                                                     radii=[g.size[0] for g in geoms], colors=color))
            elif kind == "Cylinders3D":
                out.append(rr.Cylinders3D.from_fields(lengths=[2 * g.size[1] for g in geoms],
                                                      radii=[g.size[0] for g in geoms], colors=color,
                                                      fill_mode="solid"))
            else:
                half = [[g.size[0]] * 3 if g.kind == GEOM_SPHERE else list(g.size) for g in geoms]
                out.append(getattr(rr, kind).from_fields(half_sizes=half, colors=color, fill_mode="solid"))
        return out

    def columns(self, rr, body_pos: np.ndarray, body_quat: np.ndarray) -> list:
        """Every instance's world pose at each tick (``body_pos`` (T, B, 3), ``body_quat`` (T, B, 4) w x y z)."""
        cols = []
        for kind, (b, anchor, quat, _) in self.groups.items():
            q = body_quat[:, b]  # (T, n, 4)
            where = body_pos[:, b] + _rotate_many(q, anchor)
            rot = _quat_mul(q, quat)[..., [1, 2, 3, 0]]
            t, n = where.shape[:2]
            place = {"translations" if kind == "Capsules3D" else "centers": where.reshape(-1, 3)}
            cols += getattr(rr, kind).columns(quaternions=rot.reshape(-1, 4), **place).partition(np.full(t, n))
        return cols


_ARCHETYPE = {GEOM_BOX: "Boxes3D", GEOM_SPHERE: "Ellipsoids3D", GEOM_ELLIPSOID: "Ellipsoids3D",
              GEOM_CAPSULE: "Capsules3D", GEOM_CYLINDER: "Cylinders3D"}


def _rotate_many(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4) w x y z."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


SESSION_GAP_STEPS = 1_000_000  # tick numbers further apart than this belong to different sessions


def _sessions(chunks: list) -> list[list]:
    """``chunks`` grouped by session: those on the ``step`` timeline by their tick numbers (sessions number their
    ticks in blocks far apart: ``biplab.experiment.loop.STEP_BLOCK``; a gap of more than ``SESSION_GAP_STEPS``
    begins another group), the others (static, or without ``step``) together. With sessions side by side
    (``--jobs 2``) their strides interleave in the stream; a chunk merged from two of them would have its ticks
    out of row order, and Rerun's optimiser then skips the video's keyframe (GoP) batching, with a warning."""
    timed, others = [], []
    for chunk in chunks:
        if chunk.is_static or "step" not in chunk.timeline_names or not chunk.num_rows:
            others.append(chunk)
            continue
        step = chunk.to_record_batch().column("step")
        timed.append((pc.min(step).as_py(), pc.max(step).as_py(), chunk))
    groups, end = [], None
    for first, last, chunk in sorted(timed, key=lambda t: t[0]):
        if end is None or first > end + SESSION_GAP_STEPS:
            groups.append([])
            end = last
        groups[-1].append(chunk)
        end = max(end, last)
    return [g for g in ([others] + groups) if g]


def _footerless_stream(rr, path: pathlib.Path):
    """The chunks of a recording written as a stream (no footer, by design: the module doc), without the reader's
    warning that it has none."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return rr.chunk.RrdReader(str(path)).stream()


SUPPORT_DECIMALS = 3  # the support polygon's vertices are logged to the millimetre


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a * b`` of quaternions (..., 4) w x y z."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(np.broadcast_to(b, a.shape), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _changed_rows(rows: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """The indices of the rows of one array (T, ...) that differ from the row before them (the first from
    ``previous``, None: it differs): where any value does (NaN differs from NaN, as ``np.array_equal`` has it)."""
    rows = np.asarray(rows)
    before = np.concatenate([rows[:1] if previous is None else np.asarray(previous)[None], rows[:-1]])
    differs = (rows != before).reshape(len(rows), -1).any(axis=1)
    if previous is None:
        differs[0] = True
    return np.flatnonzero(differs)


def _support_changes(support: list, previous: np.ndarray | None) -> tuple[list, np.ndarray]:
    """The support polygons (k, 2) to the millimetre, and the indices of those that differ from the one before
    them (the first from ``previous``, the last one logged; None: it differs). The contact points jitter by
    micrometres from tick to tick, which no one sees, and unrounded nearly every tick would log a new polygon.
    The vertices are rounded all at once, and a -0.0 is made 0.0, so that equal polygons have equal bytes."""
    polygons = [np.asarray(p, dtype=float).reshape(-1, 2) for p in support]
    flat = np.round(np.concatenate(polygons), SUPPORT_DECIMALS) + 0.0
    ends = np.cumsum([len(p) for p in polygons]).tolist()
    polygons = [flat[a:b] for a, b in zip([0] + ends[:-1], ends)]
    keys = [p.tobytes() for p in polygons]  # equal bytes: equal vertex counts and values (no NaN in a hull)
    first = previous is None or keys[0] != previous.tobytes()
    return polygons, np.flatnonzero([first] + [keys[i] != keys[i - 1] for i in range(1, len(keys))])


def _closed_strip(polygon: np.ndarray) -> np.ndarray:
    """A polygon (k, 2) on the floor as a closed strip (k + 1, 3): its vertices at z = 0 and the first again."""
    strip = np.zeros((len(polygon) + 1, 3))
    strip[:-1, :2] = polygon
    strip[-1, :2] = polygon[0]
    return strip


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
        hx = min(g.size[0] or FLOOR_HALF_SIZE_M, FLOOR_HALF_SIZE_M)
        hy = min(g.size[1] or FLOOR_HALF_SIZE_M, FLOOR_HALF_SIZE_M)
        return rr.Boxes3D(half_sizes=[[hx, hy, 0.0005]], centers=[[g.pos[0], g.pos[1], g.pos[2] - 0.0005]],
                          colors=[FLOOR_COLOR], fill_mode="solid")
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
