"""Manipulability ellipsoids (§III-C, Eqs. 3–4) drawn at every arm's object frame.

The core gives each robot's translational velocity ellipsoid: principal directions (the SVD's left singular
vectors, columns of ``axes``) and radii (the singular values). An icosphere of radius 1 scaled by the radii
along its local axes and turned by R = axes (made right-handed) is exactly that ellipsoid. The active arm's is
solid, the candidates' translucent; arms without an ellipsoid this cycle (unreachable) are hidden.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import viser

from robots.geometry.se3 import matrix_to_quat
from robots.selection.selection_result import ManipulabilityEllipsoid

Array = npt.NDArray[np.float64]

ACTIVE_OPACITY = 0.85
CANDIDATE_OPACITY = 0.25
MIN_RADIUS_M = 1e-4
"""Radii are drawn at least this large so a singular direction stays visible as a flat disc [m]."""


@dataclass(frozen=True)
class EllipsoidPose:
    """How to place a unit icosphere so that it becomes the ellipsoid."""

    position: Array
    """(3,) centre in the world [m]."""
    wxyz: Array
    """(4,) orientation whose local x, y, z are the principal directions."""
    scale: Array
    """(3,) radii along local x, y, z [m/s per unit joint speed, drawn in m]."""


def ellipsoid_pose(ellipsoid: ManipulabilityEllipsoid, *, display_gain: float = 1.0) -> EllipsoidPose:
    """The icosphere pose of ``ellipsoid``; ``display_gain`` [m per (m/s)] scales the radii for display.

    ``axes`` columns are orthonormal but an SVD may return a reflection (det −1): flipping the last column
    keeps the same ellipsoid (it is symmetric) and makes a rotation.
    """
    axes = np.asarray(ellipsoid.axes, dtype=np.float64)
    radii = np.asarray(ellipsoid.radii, dtype=np.float64)
    centre = np.asarray(ellipsoid.center, dtype=np.float64)
    if axes.shape != (3, 3) or radii.shape != (3,) or centre.shape != (3,):
        raise ValueError(f"ellipsoid shapes: axes {axes.shape}, radii {radii.shape}, centre {centre.shape}")
    if not (np.all(np.isfinite(axes)) and np.all(np.isfinite(radii)) and np.all(np.isfinite(centre))):
        raise ValueError("ellipsoid has non-finite values")
    R = axes.copy()
    if np.linalg.det(R) < 0.0:
        R[:, 2] = -R[:, 2]
    return EllipsoidPose(
        position=centre,
        wxyz=matrix_to_quat(R),
        scale=np.maximum(radii * display_gain, MIN_RADIUS_M),
    )


class EllipsoidLayer:
    """One icosphere per robot, created once; :meth:`update` only moves, scales and fades them."""

    def __init__(
        self, scene: viser.SceneApi, robot_ids: Iterable[str], colors: Mapping[str, tuple[int, int, int]]
    ) -> None:
        self._handles: dict[str, viser.IcosphereHandle] = {
            rid: scene.add_icosphere(
                f"/ellipsoids/{rid}",
                radius=1.0,
                color=colors.get(rid, (200, 200, 200)),
                subdivisions=3,
                opacity=CANDIDATE_OPACITY,
                visible=False,
                cast_shadow=False,
                receive_shadow=False,
            )
            for rid in robot_ids
        }
        self.display_gain = 0.3
        """Drawn radius per singular value [m per (m/s)]: RX60 σ are ~1 m/s per rad/s."""

    def update(self, ellipsoids: Mapping[str, ManipulabilityEllipsoid | None], active: str | None) -> None:
        for rid, handle in self._handles.items():
            e = ellipsoids.get(rid)
            pose = None
            if e is not None:
                try:
                    pose = ellipsoid_pose(e, display_gain=self.display_gain)
                except ValueError:
                    pose = None
            if pose is None:
                if handle.visible:
                    handle.visible = False
                continue
            handle.position = pose.position
            handle.wxyz = pose.wxyz
            handle.scale = (float(pose.scale[0]), float(pose.scale[1]), float(pose.scale[2]))
            opacity = ACTIVE_OPACITY if rid == active else CANDIDATE_OPACITY
            if handle.opacity != opacity:
                handle.opacity = opacity
            if not handle.visible:
                handle.visible = True
