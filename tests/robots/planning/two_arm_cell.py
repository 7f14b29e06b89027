"""A small two-arm cell for the planning and safety tests: two RX60 bases facing each other 1.0 m apart."""

from __future__ import annotations

import math

import numpy as np

from config.schema import BoxObstacle, CameraConfig, CellConfig, ObjectConfig, Pose, RobotConfig
from robots.geometry.se3 import translation

HALF_GAP_M = 0.5
OBJECT_X_M = 0.1
OBJECT_Z_M = 0.3


def object_pose() -> np.ndarray:
    """(4, 4) the cube's initial pose in the world."""
    return translation(OBJECT_X_M, 0.0, OBJECT_Z_M)


def two_arm_cell(*, camera: bool = False, obstacle: bool = False) -> CellConfig:
    """R1 at x = −0.5 m facing +x, R2 at x = +0.5 m facing −x, the cube at (0.1, 0, 0.3) m.

    R1 holds it with grasp 1 (face −x). R2 reaches the +z face (from above) along its whole approach, the
    +y face's pre-grasp too. (The +x face is not usable while R1 holds −x: with the TCP at the cube's centre
    and both jaws closing along object y, the two grippers' finger tips meet in the cube's centre plane.)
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
        # 0.3 m behind the cube's x at y = −0.6, optical axis (local +z) along world +y; its line of
        # sight to the cube crosses R1's swing toward −y
        c = math.cos(-math.pi / 4)
        cam = CameraConfig(pose=Pose(position=(OBJECT_X_M - 0.3, -0.6, OBJECT_Z_M), orientation=(c, -c, 0.0, 0.0)))
    box_pose = Pose(position=(OBJECT_X_M - 0.1, 0.3, 0.3))
    box = BoxObstacle(name="box", pose=box_pose, size=(0.2, 0.1, 0.6))
    obstacles = [box] if obstacle else []
    return CellConfig(
        name="two-arm test cell",
        robots=robots,
        object=ObjectConfig(
            initial_pose=Pose(position=(OBJECT_X_M, 0.0, OBJECT_Z_M)), initial_holder="R1", initial_grasp=1
        ),
        camera=cam,
        obstacles=obstacles,
    )
