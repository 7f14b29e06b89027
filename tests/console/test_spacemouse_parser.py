"""Runs the WebHID SpaceMouse parser's node tests (tests/console/spacemouse_parser.test.mjs)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed")
def test_spacemouse_report_parser_under_node() -> None:
    proc = subprocess.run(
        ["node", "--test", str(HERE / "spacemouse_parser.test.mjs")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "# fail 0" in proc.stdout, proc.stdout
    assert "# pass 5" in proc.stdout, proc.stdout
