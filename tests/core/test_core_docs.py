"""The command reference in docs/ is the live CLI's, not a stale copy."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_docs_command_reference_matches_the_live_cli():
    live = subprocess.run([sys.executable, str(ROOT / "docs" / "gen_commands.py")], capture_output=True, text=True,
                          check=True, cwd=ROOT).stdout
    assert live == (ROOT / "docs" / "commands.md").read_text(), (
        "docs/commands.md is stale: run .venv/bin/python docs/gen_commands.py > docs/commands.md")
