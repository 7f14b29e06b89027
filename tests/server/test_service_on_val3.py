"""Issue #5: the whole Virtual Robot with both arms on the val3 backend against two controller emulators.

The real service on loopback (uvicorn, selection worker process) with every robot's backend
``{kind: val3, host: 127.0.0.1, ports of its emulator}``; the emulators run in their own process
(:class:`~server.backends.val3.emulated_cell.EmulatedControllers`), started at the controller's initial joints.
The checks read what the controllers received (every JOINT_TRAJ_PT request, logged by the emulator), the
``state`` messages and the REST view.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import httpx
import numpy as np
import pytest
import websockets

from config.loader import load_cell
from config.schema import CellConfig
from robots.kinematics.arm_model import ArmModel
from server.backends.val3.controller_emulator import ReceivedPoint
from server.backends.val3.emulated_cell import EmulatedControllers
from server.backends.val3.rx60_controller import RX60_NOMINAL_SPEED_RAD_S
from server.backends.val3.simple_message import ReplyCode, SpecialSeq
from server.teleop.messages import ProtocolError
from tests.server.service_harness import running_service

pytestmark = pytest.mark.slow

STOP = int(SpecialSeq.STOP_TRAJECTORY)


@dataclass
class Val3Run:
    url: str
    service: Any
    emulators: EmulatedControllers
    cell: CellConfig
    """The cell as the service runs it (val3 backends)."""

    def call(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn()`` on the service's event loop (the service is not thread-safe)."""

        async def run() -> Any:
            return fn()

        loop = self.service._tasks[0].get_loop()
        return asyncio.run_coroutine_threadsafe(run(), loop).result(5.0)

    def received(self, robot_id: str) -> list[ReceivedPoint]:
        return list(self.emulators.get(robot_id, "received"))

    def robot_rest(self, robot_id: str) -> dict[str, Any]:
        return dict(httpx.get(f"http://{self.url}/api/robots/{robot_id}", timeout=5.0).json())


FEEDBACK_TIMEOUT_S = 0.3
"""The backends' feedback watchdog in these runs [s] (the product's default is 0.1 s, five 50 Hz frames). Here
the two "controllers" are one Python process sharing this 2-core VM with the service, its selection worker and
pytest; it is descheduled for 100-150 ms at times, which a real CS8 is not. The watchdog's own behaviour at
0.1 s is tested against the emulator alone (tests/server/backends/val3/test_val3_backend.py)."""


@contextmanager
def val3_service(*, demo: str | None = "pipe", **emulator_options: Any) -> Iterator[Val3Run]:
    with EmulatedControllers(load_cell("pipe"), **emulator_options) as emulators:
        cell = emulators.cell(feedback_timeout_s=FEEDBACK_TIMEOUT_S)
        with running_service(cell, demo=demo) as (url, app):
            yield Val3Run(url, app.state.service, emulators, cell)  # type: ignore[attr-defined]


def wait_until(cond: Callable[[], Any], timeout_s: float, what: str) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := cond():
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def service_faulted(run: Val3Run, robot_id: str, reason_part: str) -> bool:
    """The service saw ``robot_id`` fault for a reason containing ``reason_part`` (now or earlier)."""
    return any(
        e.robot_id == robot_id and not e.cleared and reason_part in e.reason for e in list(run.service.fault_log)
    )


def moving_points(run: Val3Run, robot_id: str, *, after: int = 0) -> int:
    """How many accepted points after index ``after`` moved the arm (a step over 1e-4 rad)."""
    pts = [p for p in run.received(robot_id)[after:] if p.seq >= 0 and p.reply == ReplyCode.SUCCESS]
    return sum(1 for a, b in itertools.pairwise(pts) if float(np.max(np.abs(b.q - a.q))) > 1e-4)


def wait_for_motion(run: Val3Run, robot_id: str = "R1") -> None:
    """Until the Virtual Robot follows the operator and ``robot_id`` is moving."""
    n0 = len(run.received(robot_id))
    wait_until(lambda: not run.service.held and moving_points(run, robot_id, after=n0) >= 5, 20.0, "motion")


def state_of(run: Val3Run, robot_id: str) -> dict[str, Any]:
    state = run.service.last_state
    assert state is not None
    return dict(next(r for r in state["robots"] if r["id"] == robot_id))


def check_limits_and_speed(cell: CellConfig, robot_id: str, points: list[ReceivedPoint]) -> int:
    """Every point answered SUCCESS and within the arm's limits; every point's velocity fraction at most
    min(v_max / v_nom), so no joint above v_max on the controller. Returns how many moving steps there were."""
    robot = cell.robot(robot_id)
    arm = ArmModel(robot, cell.gripper)
    f_max = min(1.0, float(np.min(arm.v_max / np.asarray(RX60_NOMINAL_SPEED_RAD_S))))
    checked = 0
    previous: ReceivedPoint | None = None
    for p in points:
        if p.seq == STOP:
            previous = None  # the next point starts from where the arm stopped
            continue
        assert p.reply == ReplyCode.SUCCESS, f"{robot_id}: controller answered {p.reply.name} to seq {p.seq}"
        assert np.all(p.q >= arm.q_lower - 1e-9), (robot_id, p.seq, p.q)
        assert np.all(p.q <= arm.q_upper + 1e-9), (robot_id, p.seq, p.q)
        assert 0.0 < p.velocity <= f_max + 1e-9, (robot_id, p.seq, p.velocity, f_max)
        if previous is not None:
            # The controller runs movej from the previous point at p.velocity of its nominal speeds (the
            # slowest joint sets the time): with p.velocity ≤ min(v_max / v_nom), asserted above, no joint
            # goes above v_max, however large the step. A point may carry several ticks of commands (the
            # sender drops a stale one after a stall), so arrival times bound nothing; the service's own
            # steps (≤ v_max·T_c per tick) are asserted on its commands (tests/robots/safety, …/planning).
            step = np.abs(p.q - previous.q)
            checked += int(float(np.max(step)) > 1e-4)
        previous = p
    return checked


# ---------------------------------------------------------------------------------------------------------
# the pipe demo


@dataclass
class PipeDemo:
    states: list[dict[str, Any]]
    received: dict[str, list[ReceivedPoint]]
    cell: CellConfig


@pytest.fixture(scope="module")
def pipe_demo() -> PipeDemo:
    with val3_service(demo="pipe") as run:

        async def observe() -> list[dict[str, Any]]:
            states: list[dict[str, Any]] = []
            async with websockets.connect(f"ws://{run.url}/ws/teleop") as ws:
                await ws.send(json.dumps({"type": "hello", "role": "observer"}))
                end = time.monotonic() + 150.0  # the demo's clock pauses while held
                while time.monotonic() < end:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 5.0))
                    if msg["type"] == "state":
                        states.append(msg)
                        if run.service.operator is None and len(states) > 10:  # the demo ended
                            break
            return states

        states = asyncio.run(observe())
        received = {r.id: run.received(r.id) for r in run.cell.robots}
        return PipeDemo(states, received, run.cell)


def test_every_point_the_controllers_received_is_within_limits_and_speed(pipe_demo: PipeDemo) -> None:
    moved = {rid: check_limits_and_speed(pipe_demo.cell, rid, pts) for rid, pts in pipe_demo.received.items()}
    assert moved["R1"] >= 100, f"R1 hardly moved: {moved}"
    assert all(not s["robots"][0]["fault"] and not s["robots"][1]["fault"] for s in pipe_demo.states), (
        "an arm faulted during a clean run"
    )
    followed = [s for s in pipe_demo.states if not s["held"]]
    assert len(followed) >= 20, "the object never followed the operator"


def test_the_pipe_demo_on_val3_hands_over(pipe_demo: PipeDemo) -> None:
    states = pipe_demo.states
    transfers = sum(1 for a, b in itertools.pairwise(states) if a["active"] != b["active"])
    assert transfers >= 2


def test_the_pipe_demo_on_val3_goes_round_twice(pipe_demo: PipeDemo) -> None:
    states = pipe_demo.states
    centre = np.array([0.0, 0.0, 0.5])
    p = np.array([s["object"]["position"] for s in states]) - centre
    angle = np.unwrap(np.arctan2(p[:, 2], p[:, 1]))
    assert abs(angle[-1] - angle[0]) >= 4 * math.pi - 0.1, (
        f"{abs(angle[-1] - angle[0]) / (2 * math.pi):.2f} turns in {len(states)} states; "
        f"the last state's reason: {states[-1]['reason']}"
    )


# ---------------------------------------------------------------------------------------------------------
# faults


def test_killing_the_holders_controller_holds_until_it_is_back_then_resumes_from_where_it_is() -> None:
    with val3_service() as run:
        svc = run.service
        wait_for_motion(run, "R1")
        run.emulators.stop("R1")  # power off mid-motion
        wait_until(lambda: "R1" in svc.faults, 3.0, "R1 faulted")
        wait_until(lambda: svc.last_state["held"] and state_of(run, "R1")["fault"], 3.0, "the state says so")
        assert state_of(run, "R1")["available"] is False
        rest = run.robot_rest("R1")
        assert rest["fault"]
        assert rest["backend"]["faulted"] is True
        with pytest.raises(ProtocolError, match="faulted"):
            run.call(svc.resume)  # the holder is faulted: nothing can carry the object

        time.sleep(0.5)
        n_before = len(run.received("R1"))
        run.emulators.start("R1")
        q_back = np.asarray(run.emulators.get("R1", "q"))
        wait_until(lambda: "R1" not in svc.faults, 10.0, "R1 reconnected")
        time.sleep(0.3)
        # still held: a held Virtual Robot sends no motion, only the new session's STOP
        assert all(p.seq < 0 for p in run.received("R1")[n_before:]), "no point while held"
        run.call(svc.resume)
        wait_until(lambda: len(run.received("R1")) > n_before + 3, 5.0, "points after reconnection")
        after = run.received("R1")[n_before:]
        assert after[0].seq == STOP, "a new session starts with STOP (whatever was buffered is dropped)"
        first = next(p for p in after if p.seq >= 0)
        arm = ArmModel(run.cell.robot("R1"), run.cell.gripper)
        T_c = run.cell.method.timing.comm_period_s
        assert np.all(np.abs(first.q - q_back) <= arm.v_max * T_c + 1e-6), (
            "the first point after reconnection starts from where the arm is, not from a pre-fault target"
        )
        wait_for_motion(run, "R1")
        check_limits_and_speed(run.cell, "R1", after)


def test_killing_the_idle_arms_controller_faults_it_and_the_other_arm_carries_on() -> None:
    with val3_service() as run:
        svc = run.service
        wait_for_motion(run, "R1")
        run.emulators.stop("R2")
        wait_until(lambda: "R2" in svc.faults, 3.0, "R2 faulted")
        wait_until(lambda: state_of(run, "R2")["fault"], 3.0, "the state says so")
        assert state_of(run, "R2")["available"] is False
        assert run.robot_rest("R2")["fault"]
        run.call(svc.resume)  # the holder is sound: the operator may go on with it
        wait_for_motion(run, "R1")
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:  # R2 is never selected while faulted
            s = svc.last_state
            assert s["active"] == "R1"
            assert s["transfer"]["to"] != "R2", s["transfer"]
            time.sleep(0.05)
        assert "R2" in svc.faults
        run.emulators.start("R2")
        wait_until(lambda: "R2" not in svc.faults, 10.0, "R2 reconnected")
        check_limits_and_speed(run.cell, "R1", run.received("R1"))


def test_failure_replies_fault_the_arm_and_hold() -> None:
    with val3_service() as run:
        svc = run.service
        wait_for_motion(run, "R1")
        run.emulators.call("R1", "fail_requests", True)
        # the next point R1 is sent is answered FAILURE (a loaded shared host can delay it)
        wait_until(lambda: service_faulted(run, "R1", "FAILURE"), 3.0, "R1 faulted")
        wait_until(lambda: svc.last_state["held"], 3.0, "held")
        backend = svc.backends["R1"]
        assert any("FAILURE" in f.reason for f in backend.fault_log)
        run.emulators.call("R1", "fail_requests", False)
        wait_until(lambda: "R1" not in svc.faults, 10.0, "R1 reconnected")
        run.call(svc.resume)
        wait_for_motion(run, "R1")


def test_garbage_from_the_controller_faults_resets_the_link_and_reconnects() -> None:
    with val3_service() as run:
        svc = run.service
        wait_for_motion(run, "R1")
        n0 = len(run.received("R1"))
        run.emulators.call("R1", "send_garbage", b"\xff" * 16, link="state")
        # the link resets and reconnects within ~0.3 s, shorter than this test may be descheduled on a
        # loaded host: read the service's fault log, not the momentary fault set
        wait_until(lambda: service_faulted(run, "R1", "bad frame on state port"), 3.0, "R1 faulted")
        assert any("bad frame on state port" in f.reason for f in svc.backends["R1"].fault_log)
        wait_until(lambda: "R1" not in svc.faults, 10.0, "R1 reconnected")
        log = run.robot_rest("R1")["fault_log"]
        assert any(not e["cleared"] for e in log), log
        assert log[-1]["cleared"], log
        assert any(p.seq == STOP for p in run.received("R1")[n0:]), "the new session started with STOP"
        run.call(svc.resume)
        wait_for_motion(run, "R1")
        check_limits_and_speed(run.cell, "R1", run.received("R1"))
