"""The schema contract and batch validation: every refusal names the table and the column."""

import pathlib
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

import biplab.record
from biplab.record import EpisodeBatch, MemorySink, schema
from biplab.record.synthetic import synthetic_episode, synthetic_lookup, synthetic_run
from _imports_helper import imports_of

RECORD_DIR = pathlib.Path(biplab.record.__file__).parent


def test_required_tables_and_columns_present():
    required = {
        "runs": "run_id status seed algorithm config started_at finished_at biplab_version heartbeat_at rrd_path",
        "episodes": "run_id phase n_strides stride leg joint iterations total_reward mean_random duration_s "
                    "sim_time_s start_deg goal_deg reached_goal lookup_misses fell end_reason stuck_moves sim_start_s",
        "steps": "run_id phase n_strides stride leg joint iteration step sim_time_s state action next_state "
                 "angle_deg goal_deg reward random_value explored q_value zmp_x zmp_y zmp_inside",
        "lookup": "run_id n_strides leg joint state action next_state q_value",
        "q_values": "run_id phase n_strides stride leg joint state action q",
        "gait": "run_id phase n_strides stride torso_x torso_y torso_yaw_deg distance_to_target objects_reached "
                "zmp_inside_ratio fell contact contact_s lost",
        "detections": "run_id phase n_strides stride step label x0 y0 x1 y1 range_m bearing_deg est_x est_y "
                      "true_x true_y",
        "checkpoints": "run_id n_strides phase stride next_step state",
    }
    for name, cols in required.items():
        assert set(cols.split()) == set(schema.TABLES[name].names), name
    for table in schema.TABLES.values():
        for col in table.columns:
            assert col.doc and col.sql_type in schema.ARROW_TYPES, (table.name, col.name)
    md = schema.schema_markdown()
    assert f"Schema version {schema.SCHEMA_VERSION}" in md and "| zmp_x | DOUBLE | m |" in md


def _batch(**replace):
    b = synthetic_episode("r", with_stride_rows=True)
    return EpisodeBatch("r", **{**{k: getattr(b, k) for k in ("episodes", "steps", "q_values", "gait",
                                                               "detections")}, **replace})


def _drop(rows, col):
    return {k: v for k, v in rows.items() if k != col}


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda b: {"steps": _drop(b.steps, "reward")}, r"steps: missing column\(s\) \['reward'\]"),
        (lambda b: {"steps": b.steps | {"bogus": b.steps["reward"]}}, r"steps: extra column\(s\) \['bogus'\]"),
        (lambda b: {"episodes": b.episodes | {"run_id": ["r"]}}, r"episodes: extra column 'run_id'"),
        (lambda b: {"episodes": b.episodes | {"phase": ["walk"]}}, r"episodes.phase: value\(s\) \['walk'\]"),
        (lambda b: {"episodes": b.episodes | {"leg": ["middle"]}}, r"episodes.leg"),
        (lambda b: {"episodes": b.episodes | {"stride": [0]}}, r"episodes.stride: value 0 below the minimum 1"),
        (lambda b: {"episodes": b.episodes | {"total_reward": [np.nan]}}, r"episodes.total_reward: 1 null/NaN"),
        (lambda b: {"episodes": b.episodes | {"iterations": ["many"]}}, r"episodes.iterations: cannot be read"),
        (lambda b: {"episodes": b.episodes | {"iterations": [2.5]}}, r"episodes.iterations: cannot be read"),
        (lambda b: {"steps": b.steps | {"reward": b.steps["reward"][:-1]}}, r"steps: columns have different"),
        (lambda b: {"episodes": {k: [] for k in b.episodes}}, r"at least one episodes row"),
        (lambda b: {"q_values": b.q_values | {"joint": ["knee"] * len(b.q_values["joint"])}},
         r"q_values: rows of episode\(s\) .*knee.* that have no episodes row"),
        (lambda b: {"gait": b.gait | {"stride": [2]}}, r"gait: rows of stride\(s\)"),
        (lambda b: {"detections": _drop(b.detections, "true_y")}, r"detections: missing column\(s\) \['true_y'\]"),
    ],
)
def test_batch_validation_names_the_problem(mutate, message):
    base = synthetic_episode("r", with_stride_rows=True)
    with pytest.raises(ValueError, match=message):
        _batch(**mutate(base)).tables()


def test_rows_accepted_as_dict_dataframe_or_arrow_alike():
    b = synthetic_episode("r", n_steps=15)
    from_dict = schema.validate_rows("steps", b.steps, "r")
    from_df = schema.validate_rows("steps", pd.DataFrame(b.steps), "r")
    from_arrow = schema.validate_rows("steps", pa.table(pd.DataFrame(b.steps)), "r")
    assert from_dict.schema == schema.TABLES["steps"].arrow_schema
    assert from_dict.equals(from_df) and from_dict.equals(from_arrow)
    # NaN reads as missing whichever way it arrives.
    assert from_dict.column("zmp_x").null_count == len(range(0, 15, 7))
    with pytest.raises(TypeError, match="column dict, a pandas DataFrame or a pyarrow Table"):
        schema.validate_rows("steps", [1, 2], "r")


def test_lookup_validation():
    schema.validate_rows("lookup", synthetic_lookup(), "r")
    sink = MemorySink()
    sink.start_run(synthetic_run("r"))
    rows = synthetic_lookup()
    with pytest.raises(ValueError, match="lookup.next_state: value -2 below the minimum -1"):
        sink.write_lookup("r", rows | {"next_state": [-2] * len(rows["state"])})
    with pytest.raises(ValueError, match="appears more than once"):
        sink.write_lookup("r", {k: v + v for k, v in rows.items()})
    assert sink.frame("lookup").empty


def test_record_never_imports_simulator_vision_rl_and_only_its_rerun_modules_import_rerun():
    banned = ("dm_control", "mujoco", "rerun", "biplab.sim", "biplab.vision", "biplab.rl", "cv2")
    rerun_modules = {"rerun_sink.py", "rerun_layout.py"}
    for path in RECORD_DIR.glob("*.py"):
        for name in imports_of(path):
            if path.name in rerun_modules and name.startswith("rerun"):
                continue
            assert not name.startswith(banned), f"{path.name} imports {name}"
    code = ("import sys, biplab.record, biplab.record.synthetic; print(sorted(m for m in sys.modules "
            f"if m.startswith({banned!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
