"""User SQL on a read-only connection: one SELECT (or EXPLAIN) statement, no file access, three output formats."""

from __future__ import annotations

import csv
import io
import json

import duckdb

from biplab.analysis.queries import AnalysisError

ALLOWED = {"SELECT", "EXPLAIN"}


def run_query(con: duckdb.DuckDBPyConnection, query: str):
    """Run one read-only statement; returns (column names, rows). Writing or failing statements raise
    AnalysisError. The connection is read-only and, after this call, has file system access disabled."""
    con.execute("SET enable_external_access = false")
    con.execute("SET lock_configuration = true")
    try:
        statements = con.extract_statements(query)
    except duckdb.Error as exc:
        raise AnalysisError(f"query failed: {_first_line(exc)}") from None
    if len(statements) != 1:
        raise AnalysisError(f"give exactly one statement, got {len(statements)}")
    kind = str(statements[0].type).rsplit(".", 1)[-1]
    if kind not in ALLOWED:
        raise AnalysisError(f"refused: a {kind} statement; analysis SQL is read-only (SELECT or EXPLAIN only)")
    try:
        cur = con.execute(query)
        rows = cur.fetchall()
        names = [d[0] for d in cur.description]
    except duckdb.Error as exc:
        raise AnalysisError(f"query failed: {_first_line(exc)}") from None
    return names, rows


def _first_line(exc: Exception) -> str:
    return " ".join(str(exc).split())[:300]


def _cell(v) -> str:
    if v is None:
        return "NULL"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def format_rows(names, rows, fmt: str) -> str:
    """The result as an aligned text table, CSV or JSON (a list of objects)."""
    if fmt == "json":
        return json.dumps([dict(zip(names, r)) for r in rows], default=str)
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(names)
        w.writerows([["" if v is None else v for v in r] for r in rows])
        return buf.getvalue().rstrip("\n")
    text = [[_cell(v) for v in r] for r in rows]
    widths = [max([len(n)] + [len(t[i]) for t in text]) for i, n in enumerate(names)]
    lines = ["  ".join(n.ljust(w) for n, w in zip(names, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.rjust(w) for c, w in zip(t, widths)) for t in text]
    lines.append(f"({len(rows)} row{'s' if len(rows) != 1 else ''})")
    return "\n".join(lines)
