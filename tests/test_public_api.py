"""biplab uses other libraries through their public API only, everywhere in the package: no ``obj._name`` on anything
but the module's own objects (self, cls), no ``from library import _name``, and no class or module of an import
patched by assigning to its attributes (a monkeypatch)."""

import ast

from _package_scan import scan

# Underscore names that are the documented public API of their library.
DOCUMENTED = {"_exit"}  # os._exit: "exit the process without calling cleanup handlers" (the os module's docs)
# Known pending cases, each to go when its owner's change lands (and then this test must fail on it no more).
PENDING = {
    # dm_control's Physics hook that rebuilds index caches when the model is reloaded; the Physics class of
    # biplab/sim/walk_to_object.py is being rewritten for speed by another change, which owns this override.
    "biplab/sim/walk_to_object.py: ._reload_from_data",
}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__")) and name not in DOCUMENTED


def _imported_names(tree) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.update(a.asname or a.name for a in node.names)
    return names


def offences(source: str, name: str) -> list[str]:
    """Every private attribute of another object, private import and monkeypatch in one module's source."""
    tree = ast.parse(source, name)
    imported = _imported_names(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                found.append(f"{name}:{node.lineno}: .{node.attr}")
        elif isinstance(node, ast.ImportFrom) and not (node.module or "").startswith("biplab") and node.level == 0:
            found += [f"{name}:{node.lineno}: from {node.module} import {a.name}" for a in node.names
                      if _private(a.name)]
        targets = node.targets if isinstance(node, ast.Assign) else \
            [node.target] if isinstance(node, (ast.AugAssign, ast.AnnAssign)) else []
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("setattr", "delattr") \
                and node.args:
            targets = [ast.Attribute(value=node.args[0], attr="?", lineno=node.lineno)]
        for t in targets:
            if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id in imported:
                found.append(f"{name}:{node.lineno}: patches {t.value.id}.{t.attr}")
    return found


def test_no_private_attribute_of_another_library_and_no_monkeypatch_in_the_package():
    found, gone = scan(offences, lambda o: f"{o.split(':')[0]}: {o.split(': ', 1)[1]}", PENDING)
    assert found == []
    assert not gone, f"no longer found, remove from PENDING: {gone}"


def test_the_check_finds_private_attributes_imports_and_patches():
    code = ("import os\nfrom biplab.rl import JointAgent\nimport numpy as np\n"
            "drawing._id = 1\nws.add_chart(chart)\nstream.write(chart._write())\nself._open = None\n"
            "from openpyxl.writer import _hidden\nfrom biplab.analysis.figures import _where\nx.__class__\n"
            "JointAgent.act = fake\nsetattr(np, 'pi', 3)\nos._exit(1)\nobj.act = fake\n")
    assert sorted(offences(code, "m.py")) == ["m.py:11: patches JointAgent.act", "m.py:12: patches np.?",
                                              "m.py:4: ._id", "m.py:6: ._write",
                                              "m.py:8: from openpyxl.writer import _hidden"]
