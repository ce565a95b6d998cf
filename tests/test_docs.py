"""The documentation stays true to the code."""

import pathlib

from biplab.record import schema_markdown

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_schema_doc_matches_the_schema():
    text = (ROOT / "docs" / "schema.md").read_text()
    assert text.split("\n\n", 2)[2].strip() == schema_markdown().strip()


def test_readme_names_the_two_commands_and_the_main_job():
    readme = (ROOT / "README.md").read_text()
    assert "python -m biplab.record" in readme
    assert '.venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest -q' in readme
