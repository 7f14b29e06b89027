"""``vrobot emulate-controller`` starts an emulator a backend can talk to, and stops on ``quit``."""

from __future__ import annotations

import subprocess
import sys
import time


def test_the_emulator_cli_serves_and_quits_on_stdin() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "emulate-controller", "--motion-port", "0", "--state-port", "0"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdin is not None
        deadline = time.monotonic() + 30.0
        line = ""
        while "emulating staubli_val3_driver" not in line:
            assert time.monotonic() < deadline, "the emulator did not start"
            line = proc.stdout.readline()
        proc.stdin.write("quit\n")
        proc.stdin.flush()
        assert proc.wait(10.0) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
