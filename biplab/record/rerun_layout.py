"""Where things live in a biplab Rerun recording: file names, timelines, entity paths and the default blueprint.

Decided here once; ``RerunSink`` writes by these names, tests read by them, the README cites them.

Timelines: ``step`` is the run's control tick (``steps.step`` in DuckDB: the same value finds the same tick);
``sim_time`` the simulated time of the session (it restarts at each session and after each fall); ``stride`` the
stride's place in the whole run (sessions in config order, each learning then executing: the 25-stride session's
execution strides are 26..50, the 50-stride session starts at 51), so that no two strides share a value.
"""

from __future__ import annotations

import pathlib

from biplab.record.schema import JOINTS, LEGS

APPLICATION_ID = "biplab"
RUNS_DIR = "runs"
TIMELINES = ("step", "sim_time", "stride")

WORLD = "/world"
FLOOR = "/world/floor"
ZMP = "/world/zmp"
COM = "/world/com"
SUPPORT = "/world/support"
LIMBS = "/world/limbs"  # every geom of the bodies below the torso (legs, feet), posed in the world frame each tick
CAMERA = "/world/camera"  # the camera's pose and pinhole (its frustum shows in 3D)
CAMERA_IMAGE = "/world/camera/image"  # JPEG frames at the vision rate
DETECTIONS = "/world/camera/detections"  # labelled 2D boxes
KEY = "/key"  # a static Markdown note of what the plots' colours and markers mean (their legends are off)
EVENTS = "/events"
RUN_EVENTS = "/events/run"  # the run's start, resumes and end (kept whole when a run is resumed)
TRACKED_BODY = "torso"  # the body the 3D view follows
JOINT_SERIES = ("angle", "commanded", "goal")
# Every joint's angles in one entity, one row a tick: a struct with a float64 field per leg, joint and series
# (``joint_field``); each joint's plot picks its fields (Rerun's component mappings). One row instead of one per
# joint makes the recording smaller, as Rerun's "plot any scalar" guide says.
JOINTS_ENTITY = "/joints"
JOINT_ARCHETYPE, JOINT_FIELD = "JointAngles", "degrees"
JOINT_COMPONENT = f"{JOINT_ARCHETYPE}:{JOINT_FIELD}"
AGENT_SERIES = ("reward", "random", "explored", "q")
# The joints' plots, in the blueprint's order: the three learning joints, then the walker's own.
JOINT_NAMES = (*JOINTS, "hip_yaw", "hip_roll", "ankle_roll")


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


def joint_field(leg: str, joint: str, series: str) -> str:
    """The field of ``JOINT_COMPONENT`` holding one joint's measured, commanded or goal angle (degrees)."""
    if series not in JOINT_SERIES:
        raise ValueError(f"joint series must be one of {JOINT_SERIES}, not {series!r}")
    return f"{leg}_{joint}_{series}"


# Series colours: the left leg in blues, the right in oranges; a joint's commanded and goal lines lighter.
LEG_COLORS = {"left": (40, 120, 230), "right": (235, 110, 30)}


def lighter(rgb, amount: float = 0.45) -> tuple[int, int, int]:
    """``rgb`` mixed with white by ``amount`` (0: itself, 1: white)."""
    return tuple(int(round(c + (255 - c) * amount)) for c in rgb)


JOINT_STYLE = {"angle": (0.0, 2.0), "commanded": (0.45, 1.0), "goal": (0.75, 1.5)}  # (lighter by, line width)
# The plots' key, once beside them: a legend inside a plot covers its data, and these small plots have no free
# corner (each series' name also shows on hover).
KEY_MARKDOWN = (
    "**Key** · left leg blue, right orange · joints: measured (dark), command (lighter), goal (lightest) · "
    "reward dots, random value diamonds, explored crosses · Q: a line per action · "
    "3D: ZMP red, CoM blue, support yellow"
)


def _joint_view(joint: str):
    """One joint's plot: both legs' measured, commanded and goal angle, read from the fields of JOINT_COMPONENT."""
    import rerun as rr
    import rerun.blueprint as rrb
    from rerun.blueprint.encodings import ComponentSourceKind, VisualizerComponentMapping

    lines = []
    for leg in LEGS:
        for series in JOINT_SERIES:
            amount, width = JOINT_STYLE[series]
            mapping = VisualizerComponentMapping(
                target="Scalars:scalars", source_kind=ComponentSourceKind.SourceComponent,
                source_component=JOINT_COMPONENT, selector=f".{joint_field(leg, joint, series)}")
            lines.append(rr.SeriesLines(names=f"{leg} {series}", colors=[lighter(LEG_COLORS[leg], amount)],
                                        widths=[width]).visualizer(mappings=[mapping]))
    return rrb.TimeSeriesView(name=f"{joint} (deg)", origin=JOINTS_ENTITY, overrides={JOINTS_ENTITY: lines},
                              plot_legend=_no_legend())


def _no_legend():
    """Plots draw no legend (it covered the first plot's data); ``KEY_MARKDOWN`` says what the colours mean."""
    import rerun.blueprint as rrb

    return rrb.PlotLegend(visible=False)


def agent_path(leg: str, joint: str, series: str) -> str:
    """``/agents/{leg}/{joint}/{reward|random|explored|q}`` (every iteration of that agent)."""
    if series not in AGENT_SERIES:
        raise ValueError(f"agent series must be one of {AGENT_SERIES}, not {series!r}")
    return f"/agents/{leg}/{joint}/{series}"


def blueprint():
    """The default layout, on the ``step`` timeline: the 3D scene following the torso | the torso camera with its
    detections over the plots' key and the event log | one plot per joint (both legs) over each learning joint's
    signals (reward, random value, explored) and its Q values, each on its own scale."""
    import rerun.blueprint as rrb

    tracked = body_path(TRACKED_BODY)
    scene = rrb.Spatial3DView(
        name="3D scene", origin=WORLD,
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, eye_up=[0, 0, 1], tracking_entity=tracked),
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.5, color=[200, 200, 200, 90]),
        background=[40, 44, 52])
    joints = [_joint_view(j) for j in JOINT_NAMES]
    signals = [rrb.TimeSeriesView(name=f"{j} reward, random, explored", origin="/agents",
                                  contents=[agent_path(leg, j, s) for leg in LEGS
                                            for s in ("reward", "random", "explored")],
                                  plot_legend=_no_legend()) for j in JOINTS]
    q = [rrb.TimeSeriesView(name=f"{j} Q(state, action)", origin="/agents",
                            contents=[agent_path(leg, j, "q") for leg in LEGS], plot_legend=_no_legend())
         for j in JOINTS]
    return rrb.Blueprint(
        rrb.Horizontal(
            scene,
            rrb.Vertical(
                rrb.Spatial2DView(name="torso camera", origin=CAMERA),
                rrb.TextDocumentView(name="key", origin=KEY),
                # The body is what a reader needs: the entity path column (which session's events) is left out,
                # so the narrow column shows the text rather than cutting it off after a word; the time column is
                # the stride (at most a few hundred), not the step, whose ticks (up to 8 digits: sessions count
                # from multiples of 10^7) the column cut to their first digit. Clicking a line still moves the
                # time cursor there.
                rrb.TextLogView(name="log", origin=EVENTS,
                                columns=rrb.TextLogColumns(timeline_columns=["stride"],
                                                           text_log_columns=["loglevel", "body"])),
                row_shares=[3, 1.8, 4],
            ),
            rrb.Vertical(
                rrb.Grid(*joints, grid_columns=3, name="joint angles"),
                rrb.Grid(*signals, *q, grid_columns=3, name="learning signals"),
            ),
            column_shares=[1.7, 1.3, 3],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="step", state="expanded"),
    )
