"""Do two biplab databases hold the same tables? EXCEPT ALL both ways over every data table of the schema.

    python tests/same_tables.py REFERENCE.duckdb OTHER.duckdb [--run RUN_ID ...]
    python tests/same_tables.py --record DIR     # the reference runs below into DIR/biplab.duckdb

Compares, per table of ``record.schema.DATA_TABLES`` (runs, episodes, steps, lookup, q_values, gait, detections),
every column but the wall-clock ones (``WALL_CLOCK``), restricted to the runs named (default: every run of the
reference, which must all be in the other file too). Prints one line per table (rows, rows only in the reference,
rows only in the other) and exits 0 when nothing differs, 1 when something does. ``checkpoints`` is left out: it
is a session's state for ``--resume``, not a result, and its encoding may change while the results stay.

Use it to check that a change keeps behaviour: ``--record`` with the old code, ``--record`` with the new code
(it records ``REFERENCE_RUNS``: vision and ground truth, one and two worker processes, three seeds, about 40 s on
two cores), compare the two files.
"""

from __future__ import annotations

import argparse
import pathlib
import subprocess
import sys

import duckdb

from biplab.record.schema import DATA_TABLES, TABLES

# Columns that differ between any two runs of the same config (when, how long, which version wrote it).
WALL_CLOCK = {"runs": {"started_at", "finished_at", "heartbeat_at", "biplab_version"},
              "episodes": {"duration_s"}}

# run id -> arguments of python -m biplab.record (with --no-rerun): small runs that still walk to an object, see
# it, learn, execute and, in the 6-stride ground-truth session, reach it and have it moved.
REFERENCE_RUNS = {"ref-s0": ["--strides", "2", "3", "--seed", "0"],
                  "ref25-s1": ["--strides", "25", "--seed", "1"],
                  "refgt-s2": ["--strides", "4", "6", "--seed", "2", "--no-vision", "--jobs", "2"]}


def record(out: pathlib.Path) -> None:
    """Record ``REFERENCE_RUNS`` with this checkout's code into ``out/biplab.duckdb``."""
    for run_id, args in REFERENCE_RUNS.items():
        subprocess.run([sys.executable, "-m", "biplab.record", "--no-rerun", "--out", str(out), "--run-id", run_id,
                        *args], check=True, stdout=subprocess.DEVNULL)


def differences(reference: str, other: str, runs: list[str] | None = None) -> dict[str, tuple[int, int, int]]:
    """Per table: (rows in the reference, rows only in the reference, rows only in the other), over ``runs``."""
    con = duckdb.connect()
    con.execute(f"ATTACH '{reference}' AS a (READ_ONLY)")
    con.execute(f"ATTACH '{other}' AS b (READ_ONLY)")
    if runs is None:
        runs = [r[0] for r in con.execute("SELECT run_id FROM a.runs ORDER BY run_id").fetchall()]
    where = "WHERE run_id IN (SELECT unnest(?::VARCHAR[]))"
    out = {}
    for name in DATA_TABLES:
        cols = ", ".join(c for c in TABLES[name].names if c not in WALL_CLOCK.get(name, ()))
        only = []
        for x, y in (("a", "b"), ("b", "a")):
            q = (f"SELECT count(*) FROM (SELECT {cols} FROM {x}.{name} {where} "
                 f"EXCEPT ALL SELECT {cols} FROM {y}.{name} {where})")
            only.append(con.execute(q, [runs, runs]).fetchall()[0][0])
        out[name] = (con.execute(f"SELECT count(*) FROM a.{name} {where}", [runs]).fetchall()[0][0], *only)
    con.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python tests/same_tables.py", description=__doc__.splitlines()[0])
    parser.add_argument("reference", nargs="?")
    parser.add_argument("other", nargs="?")
    parser.add_argument("--run", action="append", default=None, metavar="RUN_ID", help="compare these runs only")
    parser.add_argument("--record", default=None, metavar="DIR", help="record the reference runs into DIR")
    args = parser.parse_args(argv)
    if args.record is not None:
        record(pathlib.Path(args.record))
        return 0
    if args.other is None:
        parser.error("give two databases to compare (or --record DIR)")
    diff = differences(args.reference, args.other, args.run)
    for name, (rows, only_ref, only_other) in diff.items():
        print(f"{name:<11} {rows:>9} rows  {only_ref:>7} only in the reference  {only_other:>7} only in the other")
    same = all(a == b == 0 for _, a, b in diff.values())
    print("same tables" if same else "the tables differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
