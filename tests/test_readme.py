"""The README's first screen: the two quick-start commands, kept true."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
FIRST_SCREEN = README.splitlines()[:40]


def _commands():
    return [line for line in FIRST_SCREEN if line.startswith("python3 -m venv")]


def test_the_two_commands_are_on_the_first_screen():
    commands = _commands()
    assert len(commands) == 2
    assert "mmnn paper" in commands[0]
    assert commands[1].endswith(".venv/bin/pytest")


def test_ci_runs_the_readmes_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert _commands()[1] in ci.splitlines()


def test_the_first_table_bolds_at_most_one_value_per_column():
    rows = [line for line in FIRST_SCREEN if line.startswith("|")]
    assert rows, "no table on the README's first screen"
    cells = [[c.strip() for c in row.strip("|").split("|")] for row in rows[2:]]
    for column in zip(*cells, strict=True):
        assert sum(bool(re.fullmatch(r"\*\*.*\*\*", c)) for c in column) <= 1


def test_every_linked_doc_exists():
    for name in re.findall(r"docs/([\w-]+\.md)", README):
        assert (ROOT / "docs" / name).is_file(), name
