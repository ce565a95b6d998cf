"""Test helper: the modules a Python file imports, read from its syntax tree (nothing is executed)."""

import ast
import pathlib


def imports_of(path: pathlib.Path):
    """Yield every module name an ``import`` or ``from ... import`` in ``path`` names."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield node.module or ""
