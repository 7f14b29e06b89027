"""Issue #4's scenarios end to end: the real service on loopback (selection worker process, sim backends), the
demo player as the operator, an observer WebSocket client checking every state message.

Invariants checked on every state message (:func:`check_state`): joints within limits; every moving link of
every arm at least the safety distance from the obstacles and the camera's line of sight (ArmModel +
CollisionScene on the reported joints; a holder's fingers excepted from the line of sight, as in the
evaluator); every pair of arms at least the safety distance apart (the two grippers on the shared cube
during a handover at least the handover margin); at least one arm holding the object.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import math
import os
import signal
import time
from typing import Any

import numpy as np
import pytest
import websockets

from config.loader import load_cell
from config.schema import CellConfig
from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_pair_distances
from robots.kinematics.arm_model import ArmModel
from server.teleop.client import TeleopClient
from tests.server.service_harness import TOKEN, running_service


class Checker:
    """Checks every state message of a run against the cell's limits and obstacles."""

    def __init__(self, cell: CellConfig) -> None:
        self.cell = cell
        self.arms = {r.id: ArmModel(r, cell.gripper) for r in cell.robots}
        self.scene = CollisionScene(cell)
        self.margin = cell.method.collision.safety_distance
        self.states: list[dict[str, Any]] = []

    def check_state(self, s: dict[str, Any]) -> None:
        self.states.append(s)
        assert any(r["holding"] for r in s["robots"]), f"cycle {s['cycle']}: nobody holds the object"
        T_obj = np.eye(4)
        T_obj[:3, 3] = s["object"]["position"]
        for r in s["robots"]:
            arm = self.arms[r["id"]]
            q = np.asarray(r["q"], dtype=np.float64)
            assert np.all(q >= arm.q_lower - 1e-9), (s["cycle"], r["id"], q)
            assert np.all(q <= arm.q_upper + 1e-9), (s["cycle"], r["id"], q)
            moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]
            fingers = [moving.index(i) for i, c in enumerate(arm.capsules) if c.name.startswith("gripper_finger")]
            jaw = self.cell.object.size if r["holding"] else None
            seg = arm.capsule_segments(q[None], jaw_width=jaw)[:, moving]
            d = self.scene.link_distances(
                seg,
                arm.capsule_radii[moving],
                T_world_object=T_obj[None],
                exclude_links_from_los=fingers if r["holding"] else (),
            )
            assert float(d.min_distance[0]) >= self.margin - 1e-3, (
                f"cycle {s['cycle']}: {r['id']} {1000 * float(d.min_distance[0]):.1f} mm from an obstacle"
            )
        self.check_arm_distances(s)

    def check_arm_distances(self, s: dict[str, Any]) -> None:
        """Every capsule pair of two arms at least the safety distance apart; the two grippers of the arms in
        a transfer (approach to retreat: both grippers at the shared cube) at least the handover margin, the
        guard's rule."""
        handover = self.cell.method.collision.handover_safety_distance
        robots = s["robots"]
        tr = s["transfer"]
        in_transfer = {tr["from"], tr["to"]} if tr["phase"] != "none" else set()
        for a, b in itertools.combinations(robots, 2):
            arm_a, arm_b = self.arms[a["id"]], self.arms[b["id"]]
            seg_a = arm_a.capsule_segments(
                np.asarray(a["q"])[None], jaw_width=self.cell.object.size if a["holding"] else None
            )[0]
            seg_b = arm_b.capsule_segments(
                np.asarray(b["q"])[None], jaw_width=self.cell.object.size if b["holding"] else None
            )[0]
            D = capsule_pair_distances(seg_a, arm_a.capsule_radii, seg_b, arm_b.capsule_radii)
            margins = np.full(D.shape, self.margin)
            if {a["id"], b["id"]} <= in_transfer:
                ga = np.array([c.name.startswith("gripper") for c in arm_a.capsules])
                gb = np.array([c.name.startswith("gripper") for c in arm_b.capsules])
                margins[np.ix_(ga, gb)] = handover
            i, j = np.unravel_index(int(np.argmin(D - margins)), D.shape)
            assert D[i, j] >= margins[i, j] - 1e-3, (
                f"cycle {s['cycle']}: {a['id']}'s {arm_a.capsules[i].name} {1000 * D[i, j]:.1f} mm from "
                f"{b['id']}'s {arm_b.capsules[j].name} (margin {1000 * margins[i, j]:.0f} mm)"
            )


async def _observe(url: str, checker: Checker, *, until: Any, timeout_s: float) -> None:
    async with websockets.connect(f"ws://{url}/ws/teleop") as ws:
        await ws.send(json.dumps({"type": "hello", "role": "observer"}))
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 5.0))
            if msg["type"] != "state":
                continue
            checker.check_state(msg)
            if until(msg):
                return


def _orbit_angle(states: list[dict[str, Any]], centre: np.ndarray) -> float:
    """Accumulated angle of the object about the pipe's axis (x) [rad]."""
    p = np.array([s["object"]["position"] for s in states]) - centre
    a = np.unwrap(np.arctan2(p[:, 2], p[:, 1]))
    return float(abs(a[-1] - a[0]))


@pytest.mark.slow
def test_a_single_arm_cannot_orbit_the_pipe() -> None:
    """The same orbit in a cell with only R1: the service holds with a reason before the turn completes."""
    cell = load_cell("pipe")
    cell = cell.model_copy(update={"robots": [r for r in cell.robots if r.id == "R1"]})
    checker = Checker(cell)
    centre = np.asarray(next(o for o in cell.obstacles if o.name == "pipe").pose.position)
    with running_service(cell, demo="pipe") as (url, _app):
        asyncio.run(_observe(url, checker, until=lambda s: s["held"] and s["reason"], timeout_s=60.0))
    last = checker.states[-1]
    assert last["held"], "the single arm never held"
    assert last["reason"]
    assert _orbit_angle(checker.states, centre) < 2 * math.pi


@pytest.fixture(scope="module")
def pipe_orbit() -> Checker:
    """One run of the pipe demo with both arms, every state message checked (safety invariants) as it came."""
    cell = load_cell("pipe")
    checker = Checker(cell)
    with running_service(cell, demo="pipe") as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]
        # the demo pauses its clock while the object is held or lags; a stalling VM can stretch it past 85 s
        asyncio.run(_observe(url, checker, until=lambda s: svc.operator is None, timeout_s=150.0))
    return checker


@pytest.mark.slow
def test_the_pipe_orbit_hands_over_and_the_object_follows_except_while_held(pipe_orbit: Checker) -> None:
    states = pipe_orbit.states
    transfers = sum(1 for a, b in itertools.pairwise(states) if a["active"] != b["active"])
    assert transfers >= 2
    for s in states:
        if not s["held"]:
            dp = np.linalg.norm(np.subtract(s["object"]["position"], s["target"]["position"]))
            assert dp <= 0.005


@pytest.mark.slow
def test_the_pair_orbits_the_pipe_twice(pipe_orbit: Checker) -> None:
    centre = np.asarray(next(o for o in pipe_orbit.cell.obstacles if o.name == "pipe").pose.position)
    assert _orbit_angle(pipe_orbit.states, centre) >= 4 * math.pi - 0.1


@pytest.mark.slow
def test_inspection_turn_hands_over_before_the_line_of_sight() -> None:
    """The demo turns the cube on about z, unpaced: R1 hands it to R2 before its gripper enters the camera's
    view (every state checked). How far the pair gets is the task table's ``turn_+z`` (today ~67°, then the
    Virtual Robot holds; issue 11 is about going on)."""
    cell = load_cell("inspection")
    checker = Checker(cell)
    with running_service(cell, demo="inspection") as (url, _app):
        asyncio.run(_observe(url, checker, until=lambda s: False, timeout_s=30.0))
    actives = {s["active"] for s in checker.states}
    assert actives == {"R1", "R2"}, "no transfer happened during the turn"


def test_operator_disconnect_holds() -> None:
    with running_service(load_cell("inspection")) as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]

        async def scenario() -> None:
            async with TeleopClient.connect(url, token=TOKEN) as op:
                await op.resume(wait=False)
                await asyncio.sleep(0.3)
            t0 = time.monotonic()
            while not svc.held:
                assert time.monotonic() - t0 < 1.0
                await asyncio.sleep(0.005)
            assert "operator disconnected" in (svc.hold_reason or "")

        asyncio.run(scenario())


def test_a_hold_freezes_every_arm_and_gripper() -> None:
    """While held, no arm moves: no joint or gripper command reaches a backend, the measured joints stay."""
    with running_service(load_cell("inspection")) as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]

        async def scenario() -> None:
            async with TeleopClient.connect(url, token=TOKEN) as op:
                await op.resume(wait=False)
                await asyncio.sleep(0.5)  # the idle arm heads for its posture, the holder tracks the target
                await op.hold(timeout_s=1.0)
                assert svc.held
                await asyncio.sleep(0.1)  # the last command in flight completes (≤ one comm period)
                sent = {rid: b.commands_received for rid, b in svc.backends.items()}
                grippers = {rid: b.gripper.commanded_closed for rid, b in svc.backends.items()}
                q = {rid: b.feedback().q.copy() for rid, b in svc.backends.items()}
                await asyncio.sleep(1.0)  # seven selection cycles: transfers and idle moves would show
                assert {rid: b.commands_received for rid, b in svc.backends.items()} == sent
                assert {rid: b.gripper.commanded_closed for rid, b in svc.backends.items()} == grippers
                for rid, b in svc.backends.items():
                    np.testing.assert_array_equal(b.feedback().q, q[rid])

        asyncio.run(scenario())


def test_a_dead_selection_worker_holds_with_the_reason_and_is_restarted() -> None:
    with running_service(load_cell("inspection")) as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]
        assert svc.worker is not None
        assert svc.worker.alive
        first_pid = svc.worker.pid

        async def scenario() -> None:
            async with websockets.connect(f"ws://{url}/ws/teleop") as ws:
                await ws.send(json.dumps({"type": "hello", "role": "operator", "token": TOKEN}))
                await ws.recv()
                await ws.send(json.dumps({"type": "resume"}))
                await asyncio.sleep(0.3)
                os.kill(first_pid, signal.SIGKILL)
                end = time.monotonic() + 3.0
                while time.monotonic() < end:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 2.0))
                    # the first hold reason latches (a host stall may have held it first): the worker's death
                    # must hold it in any case
                    if msg["type"] == "state" and msg["held"] and not svc.worker.alive:
                        return
                raise AssertionError("no hold after the worker died")

        asyncio.run(scenario())
        deadline = time.monotonic() + 30.0
        while not (svc.worker.alive and svc.worker.pid != first_pid):
            assert time.monotonic() < deadline, "the worker was not restarted"
            time.sleep(0.1)


def test_demos_start_and_stop_from_the_service_and_an_operator_blocks_them() -> None:
    with running_service(load_cell("pipe")) as (url, app):
        svc = app.state.service  # type: ignore[attr-defined]
        assert svc.demo_names == ("pipe", "inspection")

        async def scenario() -> None:  # on the service's own loop: demos are asyncio tasks of that loop
            svc.start_demo("pipe")
            await asyncio.sleep(0.5)
            assert svc.demo_playing
            with pytest.raises(ValueError, match="already playing"):
                svc.start_demo("inspection")
            svc.stop_demo()
            await asyncio.sleep(0.2)
            assert not svc.demo_playing
            assert svc.held  # the demo (the operator) left: the Virtual Robot holds
            async with websockets.connect(f"ws://{url}/ws/teleop") as op:
                await op.send(json.dumps({"type": "hello", "role": "operator", "token": TOKEN}))
                await op.recv()
                with pytest.raises(ValueError, match="operator is connected"):
                    svc.start_demo("pipe")

        fut = asyncio.run_coroutine_threadsafe(scenario(), svc._tasks[0].get_loop())
        fut.result(20.0)
