"""Where things live in a biplab Rerun recording: file names, timelines, entity paths and the default blueprint.

Decided here once; ``RerunSink`` writes by these names, tests read by them, the README cites them.

Timelines: ``step`` is the run's control tick (``steps.step`` in DuckDB: the same value finds the same tick);
``sim_time`` the simulated time of the session (it restarts at each session and after each fall); ``stride`` the
stride's place in the whole run (sessions in config order, each learning then executing: the 25-stride session's
execution strides are 26..50, the 50-stride session starts at 51), so that no two strides share a value.
"""

from __future__ import annotations

import pathlib

APPLICATION_ID = "biplab"
RUNS_DIR = "runs"
TIMELINES = ("step", "sim_time", "stride")

WORLD = "/world"
FLOOR = "/world/floor"
ZMP = "/world/zmp"
COM = "/world/com"
SUPPORT = "/world/support"
CAMERA = "/world/camera"  # the camera's pose and pinhole (its frustum shows in 3D)
CAMERA_IMAGE = "/world/camera/image"  # JPEG frames at the vision rate
DETECTIONS = "/world/camera/detections"  # labelled 2D boxes
EVENTS = "/events"
RUN_EVENTS = "/events/run"  # the run's start, resumes and end (kept whole when a run is resumed)
JOINT_SERIES = ("angle", "commanded", "goal")
AGENT_SERIES = ("reward", "random", "explored", "q")


def rrd_relpath(run_id: str) -> str:
    """The recording's path relative to the output directory (what ``runs.rrd_path`` stores)."""
    return f"{RUNS_DIR}/{run_id}.rrd"


def rrd_path(out_dir, run_id: str) -> pathlib.Path:
    """The recording of ``run_id`` under the output directory ``out_dir``."""
    return pathlib.Path(out_dir) / rrd_relpath(run_id)


def body_path(body: str) -> str:
    """Entity of a body: its Transform3D moves every geom logged beneath it."""
    return f"{WORLD}/bodies/{body}"


def geom_path(body: str, geom: str) -> str:
    """Entity of one geom of a body (static, in the body's frame)."""
    return f"{body_path(body)}/{geom}"


def joint_path(leg: str, joint: str, series: str) -> str:
    """``/joints/{leg}/{joint}/{angle|commanded|goal}`` (degrees, every control step)."""
    if series not in JOINT_SERIES:
        raise ValueError(f"joint series must be one of {JOINT_SERIES}, not {series!r}")
    return f"/joints/{leg}/{joint}/{series}"


def agent_path(leg: str, joint: str, series: str) -> str:
    """``/agents/{leg}/{joint}/{reward|random|explored|q}`` (every iteration of that agent)."""
    if series not in AGENT_SERIES:
        raise ValueError(f"agent series must be one of {AGENT_SERIES}, not {series!r}")
    return f"/agents/{leg}/{joint}/{series}"


def blueprint():
    """The default layout: 3D scene | camera with detections over the event log | joint angles over learning signals."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="3D scene", origin=WORLD),
            rrb.Vertical(
                rrb.Spatial2DView(name="torso camera", origin=CAMERA),
                rrb.TextLogView(name="log", origin=EVENTS),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="joint angles", origin="/joints"),
                rrb.TimeSeriesView(name="learning signals", origin="/agents"),
            ),
            column_shares=[2, 1, 2],
        ),
        collapse_panels=False,
    )
