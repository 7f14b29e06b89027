"""``vrobot check-cell FILE``: is this cell file usable, and what can its arms reach?

Exit codes: 0 the cell is valid; 1 it is not (every problem on its own line, ``field.path: reason``, e.g.
``robots.1.base.position.1: Input should be a valid number``), or its initial holder does not reach the
object's initial pose; 2 the file cannot be read or is not YAML. For a valid cell it prints, per arm and
grasp, whether the IK within the joint limits reaches the object's initial pose and over what share of a
full turn of the object about the vertical, and which arms can take part in a handover there.
"""

from __future__ import annotations

import argparse
import sys

from config.loader import CellConfigError, load_cell


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="a cell YAML file (or a built-in cell name: inspection, pipe)")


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
    return status
