"""biplab.rl stays pure: numpy and a few stdlib modules, never the simulator, vision or I/O libraries."""

import pathlib
import subprocess
import sys

import biplab.rl
from _imports_helper import imports_of

RL_DIR = pathlib.Path(biplab.rl.__file__).parent
ALLOWED = {"__future__", "copy", "dataclasses", "math", "typing", "numpy", "biplab"}


def test_rl_imports_only_numpy_stdlib_and_itself():
    files = sorted(RL_DIR.glob("*.py"))
    assert len(files) >= 6
    for path in files:
        for name in imports_of(path):
            top = name.split(".")[0]
            assert top in ALLOWED, f"{path.name} imports {name}"
            if top == "biplab":
                assert name.startswith("biplab.rl"), f"{path.name} imports {name}"


def test_importing_rl_loads_no_simulator():
    code = (
        "import sys, biplab.rl, biplab.rl.toy; "
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "{'mujoco', 'dm_control', 'rerun', 'duckdb', 'pandas', 'cv2', 'openpyxl', 'matplotlib'} "
        "or m.startswith(('biplab.sim', 'biplab.vision', 'biplab.record'))]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
