"""The module map is enforced: every import of every module of biplab/ (at any depth, inside functions too, read from
the syntax tree) must be one the README's module map allows, no library module imports a command, and no modules
import each other in a cycle. Then, by loading: the leaves load no other leaf, and record and vision never load the
simulator."""

import ast
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).parents[1]
PACKAGE = ROOT / "biplab"
LEAVES = ("biplab.sim", "biplab.vision", "biplab.rl", "biplab.record")


def module_map(readme: str) -> dict[str, tuple[str, set[str]]]:
    """The README's module map: each module name listed -> (its unit, the units it may import)."""
    block = re.search(r"<!-- module-map -->(.*?)<!-- /module-map -->", readme, re.S)
    assert block, "README.md has no <!-- module-map --> table"
    out = {}
    for line in block.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].startswith("`"):
            continue
        names = re.findall(r"`([\w.]+)`", cells[0])
        allowed = set(re.findall(r"`([\w.]+)`", cells[1]))
        for name in names:
            out[name] = (names[0], allowed)
    return out


def modules() -> dict[str, pathlib.Path]:
    """Every module of the package by dotted name."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def imports(name: str, path: pathlib.Path, known) -> set[str]:
    """The biplab modules ``name`` imports anywhere in its file (``from pkg import sub`` names the module pkg.sub)."""
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
            found.update(subs or [base])
    return {m for m in found if m == "biplab" or m.startswith("biplab.")}


def unit_of(module: str, mapping) -> str:
    """The unit of a module: the longest name of the map that is the module or a package above it."""
    best = max((n for n in mapping if module == n or module.startswith(n + ".")), key=len, default=None)
    assert best is not None, f"{module} is in no unit of the README's module map"
    return mapping[best][0]


def is_command(path: pathlib.Path) -> bool:
    return path.name == "__main__.py" or 'if __name__ == "__main__"' in path.read_text()


def violations(mapping, mods) -> list[str]:
    """Imports the map does not allow, and library modules importing a command."""
    allowed = {unit: allow for unit, allow in mapping.values()}
    out = []
    for name, path in mods.items():
        unit = unit_of(name, mapping)
        for target in sorted(imports(name, path, mods)):
            if target not in mods:
                out.append(f"{name} imports {target}, which does not exist")
                continue
            other = unit_of(target, mapping)
            if other != unit and other not in allowed[unit]:
                out.append(f"{name} ({unit}) imports {target} ({other}): the module map does not allow it")
            if is_command(mods[target]) and not is_command(path):
                out.append(f"{name} imports the command-line module {target}")
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module, and modules that import themselves (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_import_is_one_the_module_map_allows():
    mapping, mods = module_map((ROOT / "README.md").read_text()), modules()
    assert violations(mapping, mods) == []


def test_no_modules_import_each_other_in_a_cycle():
    mods = modules()
    assert cycles({name: imports(name, path, mods) for name, path in mods.items()}) == []


def test_the_checks_find_what_they_are_for(tmp_path):
    readme = "<!-- module-map -->\n| `biplab` | |\n| `biplab.sim` | `biplab` |\n| `biplab.experiment` | " \
             "`biplab`, `biplab.sim` |\n<!-- /module-map -->\n"
    mapping = module_map(readme)
    assert mapping["biplab.sim"] == ("biplab.sim", {"biplab"})
    (tmp_path / "sim").mkdir()
    files = {"biplab.sim.walk": "def f():\n    from biplab.experiment import vision_goal\n",  # hidden in a function
             "biplab.sim.walker": "import biplab.sim.walk\n",  # a library module importing a command
             "biplab.experiment.vision_goal": "from biplab.sim import walker\n",
             "biplab.experiment.loop": "def g():\n    import biplab.experiment.parallel\n",
             "biplab.experiment.parallel": "from biplab.experiment.loop import run_session\n"}
    mods = {}
    for name, text in files.items():
        path = tmp_path / (name.replace(".", "_") + ".py")
        path.write_text(text + ('if __name__ == "__main__":\n    pass\n' if name == "biplab.sim.walk" else ""))
        mods[name] = path
    found = violations(mapping, mods)
    assert found == ["biplab.sim.walk (biplab.sim) imports biplab.experiment.vision_goal (biplab.experiment): the "
                     "module map does not allow it",
                     "biplab.sim.walker imports the command-line module biplab.sim.walk"]
    graph = {name: imports(name, path, mods) for name, path in mods.items()}
    assert cycles(graph) == [["biplab.experiment.loop", "biplab.experiment.parallel"],
                             ["biplab.experiment.vision_goal", "biplab.sim.walk", "biplab.sim.walker"]]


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
