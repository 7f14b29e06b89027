"""The cell in the 3D view, built once: both arms as their collision capsules (the URDF's links and the
gripper), obstacles, the camera with its view cone and line of sight, the cube with its six grasp points.

:meth:`CellScene.update` only moves what moves (capsules from the measured joints, the cube) and recolours
the active arm; it never adds or removes nodes.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import viser

from config.schema import (
    BoxObstacle,
    CapsuleObstacle,
    CellConfig,
    CylinderObstacle,
    MeshObstacle,
    SphereObstacle,
)
from console.meshes import capsule_mesh, cone_mesh, cylinder_mesh, segment_pose
from console.service_view import ArmLike
from robots.geometry.se3 import quat_to_matrix

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

ROBOT_COLORS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (148, 103, 189),
)
"""Per-robot colours (graphs and ellipsoids); the arm itself turns ACTIVE_COLOR while it carries the task."""
ACTIVE_COLOR = (230, 60, 40)
IDLE_OPACITY = 0.55
OBSTACLE_COLOR = (120, 120, 130)
CUBE_COLOR = (240, 200, 40)
GRASP_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Cube faces in the order of the grasps (robots.kinematics.cube_grasps)."""


def robot_colors(robot_ids: list[str]) -> dict[str, tuple[int, int, int]]:
    return {rid: ROBOT_COLORS[i % len(ROBOT_COLORS)] for i, rid in enumerate(robot_ids)}


def grasp_points_object(size: float) -> Array:
    """(6, 3) centres of the cube's faces in the object frame [m], in grasp order (+x, −x, +y, −y, +z, −z)."""
    h = size / 2.0
    return np.array([[h, 0, 0], [-h, 0, 0], [0, h, 0], [0, -h, 0], [0, 0, h], [0, 0, -h]], dtype=np.float64)


class CellScene:
    """Scene nodes of the cell; see the module docstring."""

    def __init__(self, scene: viser.SceneApi, cell: CellConfig, arms: Mapping[str, ArmLike]) -> None:
        self.cell = cell
        self.arms = dict(arms)
        ids = [r.id for r in cell.robots]
        self.colors = robot_colors(ids)
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=3.0, height=3.0, cell_size=0.1, plane="xy")
        scene.add_frame("/world", axes_length=0.15, axes_radius=0.004)
        for r in cell.robots:
            scene.add_frame(
                f"/bases/{r.id}",
                position=r.base.position,
                wxyz=r.base.orientation,
                axes_length=0.1,
                axes_radius=0.004,
            )
            scene.add_label(f"/bases/{r.id}/label", r.id, position=(0.0, 0.0, -0.03))
        self._add_obstacles(scene)
        self._add_camera(scene)
        self._capsules: dict[str, list[viser.MeshHandle]] = {}
        for rid, arm in self.arms.items():
            handles = []
            for k, cap in enumerate(arm.capsules):
                m = capsule_mesh(float(cap.radius), float(cap.half_length))
                handles.append(
                    scene.add_mesh_simple(
                        f"/arms/{rid}/{k:02d}_{cap.name}",
                        vertices=m.vertices,
                        faces=m.faces,
                        color=self.colors[rid],
                        opacity=IDLE_OPACITY,
                        flat_shading=False,
                    )
                )
            self._capsules[rid] = handles
        size = cell.object.size
        o = cell.object.initial_pose
        self.cube = scene.add_box(
            "/object",
            color=CUBE_COLOR,
            dimensions=(size, size, size),
            position=o.position,
            wxyz=o.orientation,
        )
        scene.add_frame("/object/axes", axes_length=1.5 * size, axes_radius=0.002)
        for g, p in enumerate(grasp_points_object(size)):
            scene.add_icosphere(
                f"/object/grasp_{g}_{GRASP_NAMES[g]}",
                radius=0.006,
                color=(20, 20, 20),
                position=tuple(1.05 * p),
            )
        self.target = scene.add_box(
            "/target",
            color=(40, 200, 240),
            dimensions=(size, size, size),
            wireframe=True,
            position=o.position,
            wxyz=o.orientation,
        )
        self._active: str | None = None

    def _add_obstacles(self, scene: viser.SceneApi) -> None:
        for ob in self.cell.obstacles:
            name = f"/obstacles/{ob.name}"
            pose: dict[str, Any] = {"position": ob.pose.position, "wxyz": ob.pose.orientation}
            if isinstance(ob, BoxObstacle):
                scene.add_box(name, color=OBSTACLE_COLOR, dimensions=ob.size, opacity=0.8, **pose)
            elif isinstance(ob, CylinderObstacle):
                m = cylinder_mesh(ob.radius, ob.length)
                scene.add_mesh_simple(
                    name, vertices=m.vertices, faces=m.faces, color=OBSTACLE_COLOR, opacity=0.8, **pose
                )
            elif isinstance(ob, CapsuleObstacle):
                m = capsule_mesh(ob.radius, ob.length / 2.0)
                scene.add_mesh_simple(
                    name, vertices=m.vertices, faces=m.faces, color=OBSTACLE_COLOR, opacity=0.8, **pose
                )
            elif isinstance(ob, SphereObstacle):
                scene.add_icosphere(name, radius=ob.radius, color=OBSTACLE_COLOR, opacity=0.8, **pose)
            elif isinstance(ob, MeshObstacle):
                self._add_mesh_file(scene, name, ob)
            scene.add_label(f"{name}/label", ob.name)

    def _add_mesh_file(self, scene: viser.SceneApi, name: str, ob: MeshObstacle) -> None:
        try:
            import trimesh  # viser's own dependency

            from config.schema import REPO_DIR

            path = ob.path if ob.path.startswith("/") else str(REPO_DIR / ob.path)
            mesh: Any = trimesh.load(path, force="mesh")
            mesh.apply_scale(ob.scale)
            scene.add_mesh_trimesh(name, mesh, position=ob.pose.position, wxyz=ob.pose.orientation)
        except Exception as e:  # a missing display mesh must not take the console down
            logger.warning("obstacle %s: cannot draw mesh %s: %s", ob.name, ob.path, e)

    def _add_camera(self, scene: viser.SceneApi) -> None:
        cam = self.cell.camera
        if cam is None:
            self._line_of_sight = None
            return
        fov = math.radians(cam.fov_deg)
        name = f"/camera/{cam.name}"
        # viser's frustum looks along local +z like OpenCV, the cell's camera convention
        scene.add_camera_frustum(
            name, fov=fov, aspect=4.0 / 3.0, scale=0.12, color=(30, 30, 30), **self._pose(cam.pose)
        )
        cone = cone_mesh(fov / 2.0, 1.0)
        scene.add_mesh_simple(
            f"{name}/view_cone",
            vertices=cone.vertices,
            faces=cone.faces,
            color=(120, 180, 255),
            opacity=0.12,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
        scene.add_label(f"{name}/label", cam.name)
        los = cylinder_mesh(cam.line_of_sight_radius, 1.0)
        self._line_of_sight = scene.add_mesh_simple(
            "/camera_line_of_sight",
            vertices=los.vertices,
            faces=los.faces,
            color=(120, 180, 255),
            opacity=0.2,
            cast_shadow=False,
            receive_shadow=False,
        )
        self._camera_position = np.asarray(cam.pose.position, dtype=np.float64)

    @staticmethod
    def _pose(pose: Any) -> dict[str, Any]:
        return {"position": pose.position, "wxyz": pose.orientation}

    def update(self, state: Mapping[str, Any]) -> None:
        """Move the arms, cube and target to ``state`` (a ``state`` message); recolour the active arm."""
        active = state.get("active")
        for robot in state.get("robots", ()):
            rid = robot["id"]
            arm = self.arms.get(rid)
            if arm is None:
                continue
            jaw = self.cell.object.size if robot.get("gripper") == "closed" else None
            try:
                seg = arm.capsule_segments(np.asarray(robot["q"], dtype=np.float64)[None], jaw_width=jaw)[0]
            except Exception as e:  # bad joints from a faulted backend: keep the last drawn pose
                logger.debug("%s: cannot draw q=%s: %s", rid, robot.get("q"), e)
                continue
            for handle, (a, b) in zip(self._capsules[rid], seg, strict=True):
                p, q = segment_pose(a, b)
                handle.position = p
                handle.wxyz = q
        if active != self._active:
            for rid, handles in self._capsules.items():
                color = ACTIVE_COLOR if rid == active else self.colors[rid]
                opacity = 1.0 if rid == active else IDLE_OPACITY
                for h in handles:
                    h.color = color
                    h.opacity = opacity
            self._active = active
        obj = state.get("object")
        if obj is not None:
            self.cube.position = tuple(obj["position"])
            self.cube.wxyz = tuple(obj["orientation"])
            self._update_line_of_sight(np.asarray(obj["position"], dtype=np.float64))
        tgt = state.get("target")
        if tgt is not None:
            self.target.position = tuple(tgt["position"])
            self.target.wxyz = tuple(tgt["orientation"])

    def _update_line_of_sight(self, p_object: Array) -> None:
        """The camera→object volume no link may enter (§III-D), stopping the clearance short of the object."""
        cam = self.cell.camera
        if self._line_of_sight is None or cam is None:
            return
        d = p_object - self._camera_position
        n = float(np.linalg.norm(d))
        length = n - cam.line_of_sight_clearance
        if length <= 1e-3:
            self._line_of_sight.visible = False
            return
        end = self._camera_position + d / n * length
        p, q = segment_pose(self._camera_position, end)
        self._line_of_sight.position = p
        self._line_of_sight.wxyz = q
        self._line_of_sight.scale = (1.0, 1.0, length)
        self._line_of_sight.visible = True


def object_axes_world(orientation_wxyz: npt.ArrayLike) -> Array:
    """(3, 3) the object's axes in the world (columns)."""
    return quat_to_matrix(orientation_wxyz)
