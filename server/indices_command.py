"""``vrobot indices``: RJ, Φ, CR, Reval and Q of every arm on every grasp for one object pose.

    vrobot indices --cell inspection --position 0 0 0.45 --orientation 1 0 0 0

The object is held still at the pose (default: the cell's initial pose); each (arm, grasp) is evaluated as if
that arm held it with that grasp, the other arms at ``home_q`` (:func:`server.cell_report.grasp_indices`).
RJ: Eq. (2), Φ: Eq. (8), CR: Eq. (10), Reval = RJ·Φ·CR: Eq. (11), Q: Eq. (12) as the holder (hysteresis k
included). Exit 1 for an invalid cell or pose.
"""

from __future__ import annotations

import argparse
import math
import sys

from config.loader import DEFAULT_CELL, CellConfigError, load_cell


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cell", default=DEFAULT_CELL, help="built-in cell name (inspection, pipe) or YAML path")
    parser.add_argument("--position", type=float, nargs=3, metavar=("X", "Y", "Z"), help="object position [m]")
    parser.add_argument(
        "--orientation", type=float, nargs=4, metavar=("W", "X", "Y", "Z"), help="object quaternion, w x y z"
    )


def _cell_value(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.4f}"


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from config.schema import Pose
    from robots.geometry.se3 import pose_matrix
    from server.cell_report import FACES, grasp_indices

    try:
        cell = load_cell(args.cell)
    except CellConfigError as e:
        print(e, file=sys.stderr)
        return 1
    initial = cell.object.initial_pose
    try:
        pose = Pose(
            position=tuple(args.position) if args.position else initial.position,
            orientation=tuple(args.orientation) if args.orientation else initial.orientation,
        )
    except ValidationError as e:
        for err in e.errors():
            print(f"{'.'.join(str(p) for p in err['loc'])}: {err['msg']}", file=sys.stderr)
        return 1
    rows = grasp_indices(cell, pose_matrix(pose.position, pose.orientation))
    print(f"cell {cell.name!r}, object at {list(pose.position)} m, wxyz {[round(c, 6) for c in pose.orientation]}")
    print(f"{'robot':<7}{'grasp':<8}{'RJ':>8}{'Phi':>8}{'CR':>8}{'Reval':>8}{'Q':>8}  reason")
    for r in rows:
        values = "".join(f"{_cell_value(v):>8}" for v in (r.RJ, r.Phi, r.CR, r.Reval, r.Q))
        print(f"{r.robot_id:<7}{r.grasp} ({FACES[r.grasp]}) {values}  {r.reason or ''}")
    return 0
