"""``vrobot check-cell FILE``: is this cell file usable, and what can its arms reach?

Exit codes: 0 the cell is valid; 1 it is not (every problem on its own line, ``field.path: reason``, e.g.
``robots.1.base.position.1: Input should be a valid number``), or its initial holder does not reach the
object's initial pose; 2 the file cannot be read or is not YAML. For a valid cell it prints, per arm and
grasp, whether the IK within the joint limits reaches the object's initial pose and over what share of a
full turn of the object about the vertical, and which arms can take part in a handover there.

Then what the cell can do (:mod:`server.cell_capability`): the feasibility oracle on the cell's standard tasks
(the turns about ±x, ±y, ±z at 0.25 rad/s; the orbits at 0.3 rad/s when the cell has a pipe; the carry), each
task's limit for the pair with chained handovers and for each arm alone, with the collisions, the camera's
line of sight and the handover's durations of the cell. It takes about 2 s of CPU per task (the inspection
cell: 7 tasks, 14–16 s here on a shared host); ``--quick`` samples every 2° instead of 0.5° (10 mm instead
of 5 mm along the carry; 4–5 s, the limits to within a sample), ``--no-oracle`` skips it. The oracle's
answer does not change the exit code.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from config.loader import CellConfigError, load_cell
from config.schema import CellConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a cell YAML file (or a built-in cell name: inspection, pipe)")
    what = parser.add_mutually_exclusive_group()
    what.add_argument(
        "--quick", action="store_true", help="the oracle's tasks sampled every 2° (10 mm) instead of 0.5° (5 mm)"
    )
    what.add_argument("--no-oracle", action="store_true", help="reach only: skip the feasibility oracle's tasks")


def run(args: argparse.Namespace) -> int:
    from server.cell_report import FACES, reach_table

    try:
        cell = load_cell(args.file)
    except CellConfigError as e:
        unreadable = all(path == "" for path, _ in e.problems)
        print(f"{e.source}: invalid cell", file=sys.stderr)
        for path, reason in e.problems:
            print(f"  {path or '<file>'}: {reason}", file=sys.stderr)
        return 2 if unreadable else 1
    rows = reach_table(cell)
    ids = [r.id for r in cell.robots]
    o = cell.object.initial_pose
    print(f"cell {cell.name!r}: valid ({len(cell.robots)} robots, {len(cell.obstacles)} obstacles)")
    print(f"object initial pose: position {list(o.position)} m, orientation wxyz {list(o.orientation)}")
    print("reach per arm and grasp (closed-form IK within the joint limits; turn: share of the object's")
    print("orientations about the vertical through its initial pose, 5 degrees apart)")
    print(f"  {'robot':<8}{'grasp':<9}{'at initial pose':<18}{'turn':>6}")
    for r in rows:
        at = "yes" if r.at_initial_pose else "no"
        print(f"  {r.robot_id:<8}{r.grasp} ({FACES[r.grasp]}){'':<3}{at:<18}{100 * r.turn_fraction:5.0f}%")
    reaching = {rid: {r.grasp for r in rows if r.robot_id == rid and r.at_initial_pose} for rid in ids}
    holder = cell.object.initial_holder or cell.robots[0].id
    grasp = cell.object.initial_grasp
    status = 0
    if not reaching[holder] or (grasp is not None and grasp not in reaching[holder]):
        which = "any grasp" if grasp is None else f"grasp {grasp}"
        print(f"object.initial_pose: the initial holder {holder} does not reach it with {which}", file=sys.stderr)
        status = 1
    pairs = [
        (a, b)
        for i, a in enumerate(ids)
        for b in ids[i + 1 :]
        if any(ga != gb for ga in reaching[a] for gb in reaching[b])
    ]
    if pairs:
        print(
            "handover possible at the initial pose (two different grasps reached): "
            + ", ".join(f"{a}-{b}" for a, b in pairs)
        )
    else:
        print("no pair of arms reaches the initial pose with two different grasps: no handover there")
    print("(reach only: collisions and the camera's line of sight are checked by the service at run time)")
    if status != 0:
        print("(feasibility oracle skipped: its tasks start from the initial holder at the initial pose)")
    elif not args.no_oracle:
        print_capability(cell, quick=args.quick)
    return status


def print_capability(cell: CellConfig, *, quick: bool) -> None:
    """The oracle's table: per standard task, the pair's limit with handovers and each arm's alone."""
    from server.cell_capability import QUICK_STEP, format_progress, standard_tasks, task_capability

    t0 = time.monotonic()
    ids = [r.id for r in cell.robots]
    spacing = f"{math.degrees(QUICK_STEP['rad']):g}°" if quick else "0.5°"
    print()
    print("what the cell can do (feasibility oracle: chained handovers on continuous IK branches, the joint and")
    print(f"speed limits, sigma_min, the obstacles and the line of sight; a sample every {spacing};")
    print("alone: one arm on its best grasp from the start; `vrobot feasibility CELL TASK` for the windows)")
    print(f"  {'task':<15}{'rate':<12}{'pair':<30}" + "".join(f"{rid + ' alone':<14}" for rid in ids))
    for name, task, rate in standard_tasks(cell):
        c = task_capability(cell, name, task, rate, quick=quick)
        unit = "rad/s" if c.unit == "rad" else "m/s"
        pair = "all" if c.complete else format_progress(c.pair, c.unit, c.length)
        pair += f", {c.handovers} handover{'s' if c.handovers != 1 else ''}"
        alone = "".join(
            f"{'all' if a is not None and a >= c.length else format_progress(a, c.unit, c.length):<14}"
            for a in (c.alone[rid] for rid in ids)
        )
        print(f"  {name:<15}{f'{rate:g} {unit}':<12}{pair:<30}{alone}", flush=True)
    print(f"(oracle: {time.monotonic() - t0:.1f} s)")
