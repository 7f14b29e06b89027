"""Play a built-in demo against the real service objects on SIMULATED time, as fast as the CPU allows.

The service's command tick (T_c) and selection tick (T_s) run in order on a simulated clock
(:class:`server.simulation.simulated_session.SimulatedSession`, the one harness of the task table and of
``vrobot replay`` too); the sim backends are stepped by T_c; the evaluator runs in this process. This is the
same code path as the running service minus the event loop and the worker process, so a scenario can be
diagnosed in seconds:

    python -m scripts.simulate_demo pipe --seconds 60
    python -m scripts.simulate_demo inspection --seconds 30 --verbose

It prints one line per transfer/hold change and a summary (transfers, orbit angle, worst tracking error while
not held, the smallest link distance seen, the smallest arm–arm distance).
"""

from __future__ import annotations

import argparse
import itertools
import logging
import math
from typing import Any

import numpy as np

from config.loader import load_cell
from robots.collision.collision_scene import CollisionScene
from robots.collision.segment_distance import capsule_pair_distances
from robots.geometry.se3 import pose_error
from robots.kinematics.arm_model import ArmModel
from server.simulation.simulated_session import SimulatedSession


def arm_arm_distance(arms: dict[str, ArmModel], state: dict[str, Any], size: float) -> float:
    """Smallest capsule distance between the two arms (grippers on the cube excluded while both hold) [m]."""
    robots = state["robots"]
    if len(robots) < 2:
        return math.inf
    a, b = robots[0], robots[1]
    sa = arms[a["id"]].capsule_segments(np.asarray(a["q"])[None], jaw_width=size if a["holding"] else None)[0]
    sb = arms[b["id"]].capsule_segments(np.asarray(b["q"])[None], jaw_width=size if b["holding"] else None)[0]
    D = capsule_pair_distances(sa, arms[a["id"]].capsule_radii, sb, arms[b["id"]].capsule_radii)
    return float(D.min())


def run(
    name: str,
    seconds: float,
    *,
    verbose: bool,
    selection_offset: int = 0,
    result_delay_ticks: int = 0,
    stall_probability: float = 0.0,
    seed: int = 0,
) -> dict[str, Any]:
    cell = load_cell(name)
    session = SimulatedSession(
        cell,
        seed=seed,
        selection_offset=selection_offset,
        result_delay_ticks=result_delay_ticks,
        stall_probability=stall_probability,
        demo=name,
    )
    svc = session.service
    assert svc.core is not None
    assert session.demo is not None
    player = session.demo
    arms = svc.core.arms
    scene = CollisionScene(cell)
    states: list[dict[str, Any]] = []
    worst_track = 0.0
    min_obst = math.inf
    min_arms = math.inf
    last_key: tuple[Any, ...] | None = None
    for _ in range(int(seconds / session.comm_period_s)):
        s = session.step()
        if s is None:
            continue
        states.append(s)
        if not s["held"]:
            dp, dr = pose_error(svc.T_world_object, svc.target.T_world_target)
            worst_track = max(worst_track, float(dp))
            if dp > 0.005 or dr > math.radians(2.0):
                print(
                    f"  TRACK t={s['time']:.2f} {1000 * dp:.1f} mm {math.degrees(dr):.1f} deg "
                    f"object {np.round(s['object']['position'], 3)} "
                    f"target {np.round(s['target']['position'], 3)}"
                )
        for r in s["robots"]:
            arm = arms[r["id"]]
            moving = [i for i, c in enumerate(arm.capsules) if c.name != "base_link"]
            fingers = [moving.index(i) for i, c in enumerate(arm.capsules) if c.name.startswith("gripper_finger")]
            seg = arm.capsule_segments(
                np.asarray(r["q"])[None], jaw_width=cell.object.size if r["holding"] else None
            )[:, moving]
            T = np.eye(4)
            T[:3, 3] = s["object"]["position"]
            d = scene.link_distances(
                seg,
                arm.capsule_radii[moving],
                T_world_object=T[None],
                exclude_links_from_los=fingers if r["holding"] else (),
            )
            min_obst = min(min_obst, float(d.min_distance[0]))
            if float(d.min_distance[0]) < cell.method.collision.safety_distance - 1e-3:
                print(
                    f"  VIOLATION t={s['time']:.2f} {r['id']} holding={r['holding']} "
                    f"{1000 * float(d.min_distance[0]):.1f} mm phase={s['transfer']}"
                )
        min_arms = min(min_arms, arm_arm_distance(arms, s, cell.object.size))
        key = (s["active"], s["transfer"]["phase"], s["held"], s["reason"])
        if verbose or key != last_key:
            robots = " ".join(
                f"{r['id']}:{'H' if r['holding'] else '-'}{'A' if r['available'] else 'x'}"
                f"({r['reason'] or ''} Q={r['Q'] or 0:.3f})"
                for r in s["robots"]
            )
            print(
                f"t={s['time']:6.2f} demo={player.t:6.2f} active={s['active']} "
                f"ph={s['transfer']['phase']:8s} held={s['held']!s:5s} {robots} reason={s['reason']}"
            )
            last_key = key
    session.close()
    centre = next((np.asarray(o.pose.position) for o in cell.obstacles if o.name == "pipe"), np.zeros(3))
    p = np.array([s["object"]["position"] for s in states]) - centre
    angle = float(abs(np.unwrap(np.arctan2(p[:, 2], p[:, 1]))[-1] - np.arctan2(p[0, 2], p[0, 1])))
    transfers = sum(1 for a, b in itertools.pairwise(states) if a["active"] != b["active"])
    summary = {
        "transfers": transfers,
        "orbit_rad": angle,
        "demo_s": player.t,
        "demo_duration_s": player.duration_s,
        "worst_track_mm": 1000 * worst_track,
        "min_obstacle_mm": 1000 * min_obst,
        "min_arm_arm_mm": 1000 * min_arms,
        "held_cycles": sum(1 for s in states if s["held"]),
        "cycles": len(states),
    }
    print(summary)
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demo", choices=("pipe", "inspection"))
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--verbose", action="store_true")
    parser.add_argument(
        "--selection-offset",
        type=int,
        default=0,
        help="shift the selection ticks by this many command ticks (the live service's phase varies)",
    )
    parser.add_argument(
        "--result-delay-ticks",
        type=int,
        default=0,
        help="apply each selection result this many command ticks late (the worker's compute time)",
    )
    parser.add_argument("--stall-probability", type=float, default=0.0, help="per command tick: stall 50-150 ms")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--log", default="WARNING")
    args = parser.parse_args()
    logging.basicConfig(level=args.log, format="%(relativeCreated)8.0f %(name)s %(levelname)s %(message)s")
    run(
        args.demo,
        args.seconds,
        verbose=args.verbose,
        selection_offset=args.selection_offset,
        result_delay_ticks=args.result_delay_ticks,
        stall_probability=args.stall_probability,
        seed=args.seed,
    )


if __name__ == "__main__":
    main()
