"""No function in biplab/ is longer than MAX_LINES lines of body (from its first statement after the docstring to
its last line, nested functions included), read from the syntax tree."""

import ast

from _package_scan import scan

MAX_LINES = 60
# Known remaining cases ("path qualified.name"): none. An entry must go once its function is within the limit (the
# test then fails, naming it).
KNOWN_REMAINING: frozenset[str] = frozenset()


def long_functions(source: str, name: str, limit: int = MAX_LINES) -> list[str]:
    """``name:line qualified.name (n lines)`` for every function whose body is longer than ``limit`` lines."""
    tree = ast.parse(source, name)
    qualname = {}
    for parent in ast.walk(tree):
        for child in ast.iter_child_nodes(parent):
            qualname[child] = f"{qualname[parent]}.{getattr(child, 'name', '')}" if parent in qualname and \
                hasattr(child, "name") else getattr(child, "name", "")
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if len(body) > 1 and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None),
                                                                              ast.Constant) \
                    and isinstance(body[0].value.value, str):
                body = body[1:]
            n = node.end_lineno - body[0].lineno + 1
            if n > limit:
                out.append(f"{name}:{node.lineno} {qualname[node]} ({n} lines)")
    return out


def test_no_function_in_the_package_is_longer_than_60_lines():
    long, gone = scan(long_functions, lambda f: f"{f.split(':')[0]} {f.split(' ')[1]}", KNOWN_REMAINING)
    assert long == []
    assert not gone, f"within the limit now, remove from KNOWN_REMAINING: {gone}"


def test_the_count_starts_after_the_docstring_and_includes_nested_functions():
    def function(n_body: int, doc: bool = True) -> str:
        lines = ['    """doc"""'] if doc else []
        lines += ["    def inner():", "        return 1"] + ["    x = 1"] * (n_body - 3) + ["    return x"]
        return "def f():\n" + "\n".join(lines) + "\n"

    assert long_functions(function(60), "m.py") == []
    assert long_functions(function(61), "m.py") == ["m.py:1 f (61 lines)"]
    assert long_functions(function(61, doc=False), "m.py") == ["m.py:1 f (61 lines)"]
