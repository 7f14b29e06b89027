"""A small two-arm cell for the planning and safety tests: two RX60 bases facing each other 1.0 m apart."""

from __future__ import annotations

import math

from config.schema import BoxObstacle, CameraConfig, CellConfig, ObjectConfig, Pose, RobotConfig

HALF_GAP_M = 0.5
OBJECT_Z_M = 0.45


def two_arm_cell(*, camera: bool = False, obstacle: bool = False) -> CellConfig:
    """R1 at x = −0.5 m facing +x, R2 at x = +0.5 m facing −x, the cube between them at z = 0.45 m.

    R1 holds it with grasp 1 (face −x, the tool pointing +x toward R2), so R2's natural grasp is face +x.
    ``camera``: a camera above the cube looking down (+y side), ``obstacle``: a box beside the cube.
    """
    half_yaw = math.pi / 2  # R2 turned by π about z
    robots = [
        RobotConfig(id="R1", base=Pose(position=(-HALF_GAP_M, 0.0, 0.0))),
        RobotConfig(
            id="R2",
            base=Pose(
                position=(HALF_GAP_M, 0.0, 0.0),
                orientation=(math.cos(half_yaw), 0.0, 0.0, math.sin(half_yaw)),
            ),
        ),
    ]
    cam = None
    if camera:
        # at (−0.3, −0.6, 0.45), optical axis (local +z) along world +y; its line of sight to the cube
        # crosses R1's swing toward −y
        c = math.cos(-math.pi / 4)
        cam = CameraConfig(pose=Pose(position=(-0.3, -0.6, OBJECT_Z_M), orientation=(c, -c, 0.0, 0.0)))
    box = BoxObstacle(name="box", pose=Pose(position=(-0.1, 0.3, 0.3)), size=(0.2, 0.1, 0.6))
    obstacles = [box] if obstacle else []
    return CellConfig(
        name="two-arm test cell",
        robots=robots,
        object=ObjectConfig(
            initial_pose=Pose(position=(0.0, 0.0, OBJECT_Z_M)), initial_holder="R1", initial_grasp=1
        ),
        camera=cam,
        obstacles=obstacles,
    )
