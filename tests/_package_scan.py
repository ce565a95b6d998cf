"""Test helper: run a source check over every module of biplab/ and hold its findings against known cases."""

import pathlib

ROOT = pathlib.Path(__file__).parents[1]


def scan(check, key, known: set[str]) -> tuple[list[str], list[str]]:
    """(findings of ``check(source, relative path)`` whose ``key(finding)`` is not in ``known``, entries of ``known``
    no finding has any more: they are to be removed from the test)."""
    found = [f for p in sorted((ROOT / "biplab").rglob("*.py")) for f in check(p.read_text(), str(p.relative_to(ROOT)))]
    return [f for f in found if key(f) not in known], sorted(known - {key(f) for f in found})
