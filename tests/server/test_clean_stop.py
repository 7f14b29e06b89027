"""``vrobot serve`` stopped by SIGINT or SIGTERM: the arms hold (STOP to each controller), exit 0, no traceback.

The real command in a subprocess on loopback, on the val3 backend against the controller emulators (what the
controllers received is their log), and on the simulated cell with ``--log-format json``."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
import yaml

from config.loader import load_cell
from server.backends.val3.emulated_cell import EmulatedControllers
from server.backends.val3.simple_message import SpecialSeq

TOKEN = "stop-test-token"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serve(cell: str, port: int, *extra: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "server.serve_command", "--cell", cell, "--port", str(port), "--no-viewer"]
    return subprocess.Popen(
        [*cmd, "--token", TOKEN, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )


def _wait_serving(proc: subprocess.Popen[str], port: int, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1.0).json()["cycle"] > 3:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("the service did not start")


def _stop(proc: subprocess.Popen[str], sig: signal.Signals) -> tuple[int, str, str]:
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=30.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, out, err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_exits_0_without_a_traceback_and_logs_json(sig: signal.Signals) -> None:
    port = _free_port()
    proc = _serve("inspection", port, "--log-format", "json")
    _wait_serving(proc, port)
    code, _, err = _stop(proc, sig)
    assert code == 0, err
    assert "Traceback" not in err
    records = [json.loads(line) for line in err.splitlines() if line.strip()]
    assert all({"time", "level", "logger", "message"} <= set(r) for r in records)
    messages = [r["message"] for r in records]
    assert "hold: service shutting down" in messages
    assert any(f"stopped by {sig.name}" in m for m in messages)


@pytest.mark.slow
def test_sigint_sends_stop_to_every_controller_after_its_last_point(tmp_path: Path) -> None:
    with EmulatedControllers(load_cell("pipe")) as emulators:
        cell = emulators.cell(feedback_timeout_s=0.3)
        cell_file = tmp_path / "pipe-val3.yaml"
        cell_file.write_text(yaml.safe_dump(cell.model_dump(mode="json")), encoding="utf-8")
        port = _free_port()
        proc = _serve(str(cell_file), port, "--demo", "pipe")
        _wait_serving(proc, port)
        time.sleep(1.0)  # the demo moves the arms
        code, _, err = _stop(proc, signal.SIGINT)
        assert code == 0, err
        assert "Traceback" not in err
        for r in cell.robots:
            received = list(emulators.get(r.id, "received"))
            stops = [i for i, p in enumerate(received) if p.seq == int(SpecialSeq.STOP_TRAJECTORY)]
            assert stops, f"{r.id}: no STOP"
            moving_after = [p for p in received[stops[-1] + 1 :] if p.seq >= 0]
            assert not moving_after, f"{r.id}: points after the last STOP"
