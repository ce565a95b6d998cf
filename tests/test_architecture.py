"""The module map's arrows: sim, vision, rl and record are leaves; only biplab.experiment composes them."""

import subprocess
import sys

import pytest

LEAVES = ("biplab.sim", "biplab.vision", "biplab.rl", "biplab.record")


def _loaded_after(imports: str) -> set[str]:
    code = f"import sys; {imports}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


@pytest.mark.parametrize("leaf,modules", [
    ("biplab.sim", "import biplab.sim, biplab.sim.walk, biplab.sim.walker, biplab.sim.camera"),
    ("biplab.vision", "import biplab.vision, biplab.vision.detect"),
    ("biplab.record", "import biplab.record"),
])
def test_a_leaf_loads_no_other_leaf_and_no_composer(leaf, modules):
    loaded = _loaded_after(modules)
    others = [m for m in loaded if m.startswith(tuple(x for x in LEAVES if x != leaf) + ("biplab.experiment",))]
    assert others == [], f"{leaf} loads {others}"


def test_record_and_vision_never_load_the_simulator():
    for modules in ("import biplab.record", "import biplab.vision"):
        loaded = _loaded_after(modules)
        assert not {m for m in loaded if m.split(".")[0] in {"mujoco", "dm_control"}}, modules


def test_the_composer_may_load_sim_and_vision():
    loaded = _loaded_after("import biplab.experiment.vision_goal")
    assert "biplab.vision" in loaded and "biplab.sim.camera" in loaded


def test_recording_modules_never_load_the_simulator_and_rerun_loads_only_with_its_sink():
    loaded = _loaded_after("import biplab.record, biplab.record.background, biplab.record.trace, biplab.view")
    assert not {m for m in loaded if m.split(".")[0] in {"mujoco", "dm_control", "rerun", "cv2"}}
    loaded = _loaded_after("import biplab.record.rerun_sink")
    assert "rerun" not in loaded  # imported when a RerunSink is made, not at import time
    assert not {m for m in loaded if m.startswith(("biplab.sim", "biplab.vision", "biplab.rl", "mujoco"))}
