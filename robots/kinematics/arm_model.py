"""One arm of the cell: the RX60 URDF at its base pose in the world, with the gripper, in pinocchio + coal.

The arm's task frame is the held object's (``shared/paper/EQUATIONS.md``, "The task point and grasps")::

    T_world_object = T_world_flange · T_flange_tool · T_tool_object(g)

so forward kinematics, the object Jacobian (Eqs. (3)–(8) use it) and the IK are all for the object frame.

Loading (:class:`ArmModel`):

- ``pinocchio.buildModelFromUrdf`` and ``buildGeomFromUrdf(..., pinocchio.COLLISION)``.
- The base pose ``robot.base`` is composed into the first joint's placement (and into every frame and
  geometry fixed to the universe, i.e. the base link), so pinocchio's ``data.oMi`` / ``data.oMf`` are WORLD
  poses.
- **Capsules.** Standard URDF has no capsule element and urdfdom rejects ``<capsule>``, so the URDF writes
  each collision capsule as a ``<cylinder>`` whose ``radius`` is the capsule's and whose ``length`` is that of
  the capsule's cylindrical part (hemispherical caps added at both ends, see the URDF's header). Each parsed
  ``coal.Cylinder`` is replaced by ``coal.Capsule(radius, length)``. coal 3's constructor takes the FULL
  length of the cylindrical part (``Capsule(r, lz).halfLength == lz / 2``), checked against the analytic
  distance in ``tests/robots/kinematics/test_arm_model.py``. A ``<sphere>`` becomes a capsule of length 0.
- The gripper (:mod:`robots.kinematics.parallel_gripper`): a ``tool`` frame at ``gripper.length`` along
  flange z and three capsules (body, two fingers at the open jaw width) on the flange's joint.

Batched kinematics run in numpy (:class:`robots.kinematics.serial_chain.SerialChain`) over (n, 6) joints.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from config.schema import GripperConfig, RobotConfig
from robots.errors import InvalidInputError, ModelError
from robots.geometry.se3 import pose_inverse, pose_matrix
from robots.kernel_arrays import as_kernel_array
from robots.kinematics.capsule_role import CapsuleRole
from robots.kinematics.chain_kernels import point_on_last_kernel
from robots.kinematics.flange_targets import flange_targets_kernel
from robots.kinematics.ik_solution import IkSolution, OpwSolutions
from robots.kinematics.kinematics_errors import InvalidJointInputError
from robots.kinematics.opw_inverse_kinematics import (
    checked_flange_poses,
    forward_kinematics_opw,
    nearest_solution,
    nearest_solution_unchecked,
    opw_inverse_kinematics_within_limits,
)
from robots.kinematics.opw_kernels import poses_clearly_pass_kernel
from robots.kinematics.opw_parameters import RX60_OPW, OpwParameters
from robots.kinematics.parallel_gripper import T_flange_tool as gripper_T_flange_tool
from robots.kinematics.parallel_gripper import check_jaw_width, gripper_capsules
from robots.kinematics.serial_chain import ChainFrames, SerialChain

Array = npt.NDArray[np.float64]

logger = logging.getLogger(__name__)

RIGID_TOL = 1e-9
"""Tolerance on ``RᵀR = I``, ``det R = 1`` and the last row of a homogeneous pose."""


@dataclass(frozen=True)
class CapsuleSpec:
    """One collision capsule of the arm (a link's, or the gripper's)."""

    name: str
    """Unique capsule name: the URDF link's name (``link_2``) or ``gripper_body`` / ``gripper_finger_*``."""
    link: str
    """URDF link the capsule is fixed to (``flange`` for the gripper's)."""
    radius: float
    """Capsule radius [m]."""
    half_length: float
    """Half the length of the capsule's cylindrical part (its axis segment) [m]."""
    role: CapsuleRole
    """What it is (fixed base, moving link, gripper body, finger): the checks decide by this, never by name."""


def rigid_poses(T: npt.ArrayLike, name: str, n: int | None = None) -> Array:
    """``T`` as a rigid pose (4, 4) or (m, 4, 4) (m == n when given), to :data:`RIGID_TOL` (the IK's
    check); :class:`InvalidInputError` otherwise."""
    Ta = np.asarray(T, dtype=np.float64)
    if Ta.shape[-2:] != (4, 4) or Ta.ndim not in (2, 3):
        raise InvalidInputError(name, f"expected shape (4, 4) or (n, 4, 4), got {Ta.shape}")
    if Ta.ndim == 3 and n is not None and Ta.shape[0] != n:
        raise InvalidInputError(name, f"expected {n} poses to match the configurations, got {Ta.shape[0]}")
    if not np.isfinite(Ta).all():
        raise InvalidInputError(name, "pose must be finite")
    R = Ta[..., :3, :3]
    orth = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(initial=0.0)
    det = np.abs(np.linalg.det(R) - 1.0).max(initial=0.0)
    row = np.abs(Ta[..., 3, :] - (0.0, 0.0, 0.0, 1.0)).max(initial=0.0)
    if orth > RIGID_TOL or det > RIGID_TOL or row > RIGID_TOL:
        raise InvalidInputError(name, "not a rigid transform (rotation not orthonormal or last row not 0001)")
    return Ta


def _rigid_poses_fast(T: npt.ArrayLike, name: str, n: int | None = None) -> Array:
    """:func:`rigid_poses` (the same acceptance, its errors): a kernel passes the poses clearly within
    :data:`RIGID_TOL` (half of it on RᵀR and det, the same last-row comparison); numpy decides the others."""
    Ta = np.asarray(T, dtype=np.float64)
    if Ta.ndim in (2, 3) and Ta.shape[-2:] == (4, 4) and (Ta.ndim == 2 or n is None or Ta.shape[0] == n):
        half = 0.5 * RIGID_TOL
        if poses_clearly_pass_kernel(as_kernel_array(Ta.reshape(-1, 4, 4)), RIGID_TOL, half, half, -math.inf):
            return Ta
    return rigid_poses(Ta, name, n)


def acceleration_limits(robot: RobotConfig, v_nominal: npt.ArrayLike) -> Array:
    """(6,) a_max [rad/s²] of ``robot``: its ``joint_accelerations``, else the nominal speeds ``v_nominal`` (6,)
    [rad/s] over ``time_to_speed_s``; inf on every joint when ``acceleration_limits`` is off."""
    if not robot.acceleration_limits:
        return np.full(6, np.inf)
    if robot.joint_accelerations is not None:
        return np.array(robot.joint_accelerations, dtype=np.float64)
    return np.asarray(np.asarray(v_nominal, dtype=np.float64) / robot.time_to_speed_s, dtype=np.float64)


class ArmModel:
    """Kinematic and collision model of one arm of the cell, world frame.

    Attributes:
        robot_id: the robot's id from the cell config.
        model: pinocchio model, base pose composed in (``oMi`` are world poses), extra ``tool`` frame.
        collision_model: pinocchio GeometryModel of ``coal.Capsule`` objects (links, then the gripper at
            its open jaw width).
        q_lower, q_upper: (6,) position limits [rad] (``robot.joint_lower/upper`` or the URDF's).
        v_max: (6,) speed limits [rad/s] = URDF velocity × ``robot.speed_scale``.
        a_max: (6,) acceleration limits [rad/s²] (:func:`acceleration_limits`; inf when the cell turns them
            off).
        T_world_base: (4, 4) the base link in the world.
        T_flange_tool: (4, 4) the TCP in the flange frame.
        capsules: the collision capsules, in the order of :meth:`capsule_segments`.
        capsule_radii: (n_caps,) their radii [m].
    """

    def __init__(
        self,
        robot: RobotConfig,
        gripper: GripperConfig,
        *,
        flange_frame: str = "flange",
        opw_params: OpwParameters = RX60_OPW,
    ) -> None:
        self.robot_id = robot.id
        self.gripper = gripper
        path = robot.urdf_path()
        if not path.is_file():
            raise ModelError(robot.id, f"URDF not found: {path}")
        try:
            model = pin.buildModelFromUrdf(str(path))
            collision_model = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION)
        except (RuntimeError, ValueError) as exc:
            raise ModelError(robot.id, f"cannot parse URDF {path}: {exc}") from exc

        self.T_world_base = pose_matrix(robot.base.position, robot.base.orientation)
        self._T_base_world = pose_inverse(self.T_world_base)
        M_world_base = pin.SE3(self.T_world_base)
        # the base pose goes into joint 1's placement and into everything fixed to the universe (base_link)
        model.jointPlacements[1] = M_world_base * model.jointPlacements[1]
        for frame in model.frames:
            if frame.parentJoint == 0 and frame.name != "universe":
                frame.placement = M_world_base * frame.placement

        if not model.existFrame(flange_frame):
            raise ModelError(robot.id, f"URDF has no frame {flange_frame!r}")
        flange_id = model.getFrameId(flange_frame)
        last_joint = model.njoints - 1
        if model.frames[flange_id].parentJoint != last_joint:
            raise ModelError(robot.id, f"frame {flange_frame!r} is not on the last joint of the chain")
        try:
            self._chain = SerialChain.from_pinocchio(model)
        except ValueError as exc:
            raise ModelError(robot.id, str(exc)) from exc
        if self._chain.n_joints != 6:
            raise ModelError(robot.id, f"expected a 6-joint arm, the URDF has {self._chain.n_joints}")

        self.T_flange_tool = gripper_T_flange_tool(gripper)
        T_joint_flange = model.frames[flange_id].placement.homogeneous
        self._T_joint_flange = T_joint_flange
        self._T_joint_tool = T_joint_flange @ self.T_flange_tool
        model.addFrame(
            pin.Frame("tool", last_joint, flange_id, pin.SE3(self._T_joint_tool), pin.FrameType.OP_FRAME)
        )

        self._set_limits(robot, model)
        self._load_capsules(robot, model, collision_model, flange_id)
        for arr in (self.T_world_base, self.T_flange_tool, self._T_joint_tool, self.q_lower, self.q_upper):
            arr.flags.writeable = False
        self.v_max.flags.writeable = False
        self.model = model
        self.collision_model = collision_model
        self.opw_params = opw_params
        self._ik_mismatch = self._check_opw_parameters()
        self.ik_key = (opw_params, self.q_lower.tobytes(), self.q_upper.tobytes())
        """Equal for arms whose IK differs only by the base pose (same OPW parameters and joint limits): the
        batched IK solves them in one call. Computed once (the limits are read-only)."""
        self._object_flange_cache: dict[tuple[tuple[int, ...], bytes], Array] = {}
        self._grasp_points_cache: dict[tuple[tuple[int, ...], bytes], Array] = {}
        logger.info(
            "arm %s: %s at %s, %d capsules",
            self.robot_id,
            path.name,
            self.T_world_base[:3, 3],
            len(self.capsules),
        )

    # ------------------------------------------------------------------------------------------------------
    # loading

    def _set_limits(self, robot: RobotConfig, model: pin.Model) -> None:
        urdf_lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        urdf_upper = np.array(model.upperPositionLimit, dtype=np.float64)
        lower = urdf_lower if robot.joint_lower is None else np.array(robot.joint_lower, dtype=np.float64)
        upper = urdf_upper if robot.joint_upper is None else np.array(robot.joint_upper, dtype=np.float64)
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
            raise ModelError(robot.id, f"joint limits must be finite with lower < upper: {lower}, {upper}")
        if np.any(lower < urdf_lower - 1e-9) or np.any(upper > urdf_upper + 1e-9):
            raise ModelError(
                robot.id, f"joint limits {lower}..{upper} exceed the URDF's {urdf_lower}..{urdf_upper}"
            )
        v_urdf = np.array(model.velocityLimit, dtype=np.float64)
        if not np.all(np.isfinite(v_urdf) & (v_urdf > 0.0)):
            raise ModelError(robot.id, f"URDF velocity limits must be positive: {v_urdf}")
        self.q_lower = lower
        self.q_upper = upper
        self.v_max = v_urdf * robot.speed_scale
        self.a_max = acceleration_limits(robot, v_urdf)
        self.a_max.flags.writeable = False
        model.lowerPositionLimit = lower.copy()
        model.upperPositionLimit = upper.copy()
        model.velocityLimit = self.v_max.copy()

    def _load_capsules(
        self, robot: RobotConfig, model: pin.Model, collision_model: pin.GeometryModel, flange_id: int
    ) -> None:
        M_world_base = pin.SE3(self.T_world_base)
        specs: list[CapsuleSpec] = []
        joint_index: list[int] = []  # 0: fixed in the world; i ≥ 1: on chain joint i
        local_ends: list[Array] = []  # (2, 3) axis end points in the parent joint's (or world) frame
        per_link: dict[str, int] = {}
        for obj in collision_model.geometryObjects:
            geom = obj.geometry
            if isinstance(geom, coal.Cylinder):
                radius, half = float(geom.radius), float(geom.halfLength)
            elif isinstance(geom, coal.Sphere):
                radius, half = float(geom.radius), 0.0
            else:
                raise ModelError(
                    robot.id,
                    f"collision geometry {obj.name!r} is {type(geom).__name__}: write it as <cylinder>",
                )
            # coal.Capsule(radius, lz): lz is the FULL length of the cylindrical part (halfLength = lz / 2)
            obj.geometry = coal.Capsule(radius, 2.0 * half)
            if obj.parentJoint == 0:
                obj.placement = M_world_base * obj.placement
            link = model.frames[obj.parentFrame].name
            k = per_link.get(link, 0)
            per_link[link] = k + 1
            obj.name = link if k == 0 else f"{link}_{k}"
            T = obj.placement.homogeneous
            ends = np.stack([T[:3, 3] - half * T[:3, 2], T[:3, 3] + half * T[:3, 2]])
            role = CapsuleRole.BASE if obj.parentJoint == 0 else CapsuleRole.LINK  # 0: fixed in the world
            specs.append(CapsuleSpec(obj.name, link, radius, half, role))
            joint_index.append(int(obj.parentJoint))
            local_ends.append(ends)

        last_joint = model.njoints - 1
        flange_name = model.frames[flange_id].name
        self._first_gripper_capsule = len(specs)
        for cap in gripper_capsules(self.gripper):
            a, b = np.array(cap.a_flange), np.array(cap.b_flange)
            half = 0.5 * float(np.linalg.norm(b - a))
            T_flange_cap = np.eye(4)
            T_flange_cap[:3, 3] = 0.5 * (a + b)  # every gripper capsule's axis is along flange z
            T_joint_cap = self._T_joint_flange @ T_flange_cap
            collision_model.addGeometryObject(
                pin.GeometryObject(
                    cap.name,
                    last_joint,
                    flange_id,
                    pin.SE3(T_joint_cap),
                    coal.Capsule(cap.radius, 2.0 * half),
                )
            )
            specs.append(CapsuleSpec(cap.name, flange_name, cap.radius, half, cap.role))
            joint_index.append(last_joint)
            local_ends.append(self._flange_to_joint(np.stack([a, b])))

        self.capsules: tuple[CapsuleSpec, ...] = tuple(specs)
        self.capsule_radii = np.array([c.radius for c in specs], dtype=np.float64)
        self.capsule_radii.flags.writeable = False
        self._cap_joint = np.array(joint_index, dtype=np.intp)
        self._cap_chain_joint = self._cap_joint - 1  # chain index of each capsule's joint, −1: the world
        self._cap_local = np.stack(local_ends)  # (n_caps, 2, 3)
        self._cap_local.flags.writeable = False
        self._cap_local_at: dict[float, Array] = {}
        """Capsule end points (n_caps, 2, 3) by jaw width [m] other than the open one (a few: the cube's size)."""

    def _flange_to_joint(self, points_flange: Array) -> Array:
        """Points (..., 3) from the flange frame to the last joint's frame."""
        T = self._T_joint_flange
        return points_flange @ T[:3, :3].T + T[:3, 3]

    # ------------------------------------------------------------------------------------------------------
    # argument checks

    def _check_q(self, q: npt.ArrayLike) -> Array:
        qa = np.asarray(q, dtype=np.float64)
        if qa.shape != (6,):
            raise InvalidInputError("q", f"expected shape (6,), got {qa.shape}")
        return qa

    # ------------------------------------------------------------------------------------------------------
    # batched kinematics

    def joint_poses(self, Q: npt.ArrayLike) -> Array:
        """World poses (n, 6, 4, 4) of the six joint frames (pinocchio ``oMi[1:]``) for ``Q`` (n, 6) [rad]."""
        frames = self._chain.forward(Q)
        T = np.zeros((frames.n, self._chain.n_joints, 4, 4))
        for i in range(self._chain.n_joints):
            T[:, i] = self._pack(self._chain.joint_rotation(frames, i), frames.p[i])
        return T

    @staticmethod
    def _pack(R_cols: Array, p: Array) -> Array:
        """(n, 4, 4) poses from a SoA rotation (3 cols, 3, n) and origin (3, n)."""
        n = p.shape[-1]
        T = np.empty((n, 4, 4))
        T[:, :3, :3] = R_cols.transpose(2, 1, 0)
        T[:, :3, 3] = p.T
        T[:, 3, :3] = 0.0
        T[:, 3, 3] = 1.0
        return T

    def flange_poses(self, Q: npt.ArrayLike) -> Array:
        """``T_world_flange`` (n, 4, 4) for ``Q`` (n, 6) [rad]."""
        return self._pack(*self._chain.frame_on_last(self._chain.forward(Q), self._T_joint_flange))

    def tool_poses(self, Q: npt.ArrayLike) -> Array:
        """``T_world_tool`` (n, 4, 4), the TCP, for ``Q`` (n, 6) [rad]."""
        return self._pack(*self._chain.frame_on_last(self._chain.forward(Q), self._T_joint_tool))

    def _T_last_object(self, T_tool_object: npt.ArrayLike, n: int) -> Array:
        T = rigid_poses(T_tool_object, "T_tool_object", n)
        return self._T_joint_tool @ T

    def object_poses(self, Q: npt.ArrayLike, T_tool_object: npt.ArrayLike) -> Array:
        """``T_world_object`` (n, 4, 4) = T_world_flange · T_flange_tool · T_tool_object.

        ``Q`` (n, 6) [rad]; ``T_tool_object`` (4, 4) for every sample or (n, 4, 4) one per sample.
        """
        Qa = self._chain.check_configurations(Q)
        T_last_object = self._T_last_object(T_tool_object, Qa.shape[0])
        return self._pack(*self._chain.frame_on_last(self._chain.forward(Qa), T_last_object))

    def object_jacobians(self, Q: npt.ArrayLike, T_tool_object: npt.ArrayLike) -> Array:
        """Object-frame Jacobians (n, 6, 6): ``(v_object, ω) = J · q̇``, world-aligned, at the object origin.

        Rows 0–2: linear velocity of the object's origin [m/s per rad/s]; rows 3–5: angular velocity
        [rad/s per rad/s]; both in world axes (pinocchio ``LOCAL_WORLD_ALIGNED`` of an object frame).
        The result may be a non-contiguous view (sample axis last in memory).
        """
        return self.object_jacobians_at(self.chain_frames(Q), T_tool_object)

    def chain_frames(self, Q: npt.ArrayLike) -> ChainFrames:
        """The joint frames of ``Q`` (n, 6) [rad] (checked), for :meth:`object_jacobians_at` and
        :meth:`capsule_segments_at`: one forward pass serving several queries on the same configurations."""
        return self._chain.forward(Q)

    def object_jacobians_at(self, frames: ChainFrames, T_tool_object: npt.ArrayLike) -> Array:
        """:meth:`object_jacobians` of the configurations of ``frames`` (:meth:`chain_frames`)."""
        T_last_object = self._T_last_object(T_tool_object, frames.n)
        if T_last_object.ndim == 2:  # one point for every sample
            return self._jacobians_at_points(
                frames, T_last_object[None, :3, 3], np.zeros(frames.n, dtype=np.int64)
            )
        return self._jacobians_at_points(frames, T_last_object[:, :3, 3], np.arange(frames.n, dtype=np.int64))

    def object_jacobians_indexed(
        self, frames: ChainFrames, T_tool_object: npt.ArrayLike, index: npt.ArrayLike
    ) -> Array:
        """:meth:`object_jacobians_at` with sample ``s`` holding the object at ``T_tool_object[index[s]]``.

        ``T_tool_object`` (g, 4, 4) a few grasps, ``index`` (n,) int in [0, g): the same Jacobians as
        ``object_jacobians_at(frames, T_tool_object[index])`` without building (n, 4, 4) poses.
        """
        t_last = self._grasp_points(T_tool_object)
        idx = np.asarray(index)
        if idx.shape != (frames.n,) or idx.dtype.kind not in "iu":
            raise InvalidInputError("index", f"expected ({frames.n},) integers, got {idx.shape} {idx.dtype}")
        if idx.size and (idx.min() < 0 or idx.max() >= t_last.shape[0]):
            raise InvalidInputError("index", f"grasp indices must be in [0, {t_last.shape[0]})")
        return self._jacobians_at_points(frames, t_last, idx.astype(np.int64, copy=False))

    def _grasp_points(self, T_tool_object: npt.ArrayLike) -> Array:
        """The object origins (g, 3) [m] in the last joint's frame of rigid grasps ``T_tool_object`` (g, 4, 4)
        (:func:`rigid_poses`' check and errors). Cached by value, up to 64 tables: the per-cycle evaluator
        passes the same few grasps every cycle, checked and composed the first time only (the same bytes
        get the same verdict)."""
        Ta = np.asarray(T_tool_object, dtype=np.float64)
        key = (Ta.shape, Ta.tobytes())
        t_last = self._grasp_points_cache.get(key)
        if t_last is None:
            T = rigid_poses(Ta, "T_tool_object")
            if T.ndim != 3:
                raise InvalidInputError("T_tool_object", f"expected shape (g, 4, 4), got {T.shape}")
            t_last = (self._T_joint_tool @ T)[:, :3, 3]
            t_last.flags.writeable = False
            if len(self._grasp_points_cache) >= 64:
                self._grasp_points_cache.clear()
            self._grasp_points_cache[key] = t_last
        return t_last

    def _jacobians_at_points(self, frames: ChainFrames, t_last: Array, index: npt.NDArray[np.int64]) -> Array:
        """Jacobians (n, 6, 6) at the points ``t_last[index[s]]`` (g, 3) [m] of the last joint's frame."""
        i = self._chain.n_joints - 1
        v = np.ascontiguousarray(t_last @ self._chain.P[i])  # (g, 3) = P_lastᵀ·t, the point in the axis frame
        p_o = np.empty((3, frames.n))
        point_on_last_kernel(frames.G[i], frames.p[i], v, index, p_o)
        return self._chain.point_jacobians(frames, p_o)

    def object_poses_and_jacobians(self, Q: npt.ArrayLike, T_tool_object: npt.ArrayLike) -> tuple[Array, Array]:
        """``(T_world_object (n, 4, 4), J (n, 6, 6))`` from one pass (see :meth:`object_jacobians`)."""
        Qa = self._chain.check_configurations(Q)
        T_last_object = self._T_last_object(T_tool_object, Qa.shape[0])
        frames = self._chain.forward(Qa)
        R_o, p_o = self._chain.frame_on_last(frames, T_last_object)
        return self._pack(R_o, p_o), self._chain.point_jacobians(frames, p_o)

    def capsule_segments(self, Q: npt.ArrayLike, *, jaw_width: float | None = None) -> Array:
        """World end points (n, n_caps, 2, 3) [m] of each capsule's axis, in the order of :attr:`capsules`.

        ``jaw_width`` [m]: the gap between the fingers (default ``gripper.jaw_opening``; the cube's size when
        the gripper is closed on it). Radii in :attr:`capsule_radii`.
        """
        return self.capsule_segments_at(self.chain_frames(Q), jaw_width=jaw_width)

    def capsule_segments_at(self, frames: ChainFrames, *, jaw_width: float | None = None) -> Array:
        """:meth:`capsule_segments` of the configurations of ``frames`` (:meth:`chain_frames`)."""
        local = self._cap_local
        if jaw_width is not None and (w := check_jaw_width(self.gripper, jaw_width)) != self.gripper.jaw_opening:
            cached = self._cap_local_at.get(w)
            if cached is None:  # the same end points every call at this width: built once
                cached = local.copy()
                fingers = gripper_capsules(self.gripper, jaw_width=w)
                for k, cap in enumerate(fingers):
                    cached[self._first_gripper_capsule + k] = self._flange_to_joint(
                        np.array([cap.a_flange, cap.b_flange])
                    )
                cached.flags.writeable = False
                if len(self._cap_local_at) < 16:
                    self._cap_local_at[w] = cached
            local = cached
        # one pass: moving capsules on their chain joint (index joint − 1), the fixed ones (−1) copied
        return self._chain.points_on_joints(frames, self._cap_chain_joint, local)

    def within_limits(self, Q: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """(n,) True where every joint of ``Q`` (n, 6) is within [q_lower, q_upper]."""
        Qa = self._chain.check_configurations(Q)
        return np.all((Qa >= self.q_lower) & (Qa <= self.q_upper), axis=1)

    # ------------------------------------------------------------------------------------------------------
    # single-configuration conveniences

    def tool_pose(self, q: npt.ArrayLike) -> Array:
        """``T_world_tool`` (4, 4) for ``q`` (6,) [rad]."""
        return self.tool_poses(self._check_q(q)[None])[0]

    def object_pose(self, q: npt.ArrayLike, T_tool_object: npt.ArrayLike) -> Array:
        """``T_world_object`` (4, 4) for ``q`` (6,) [rad] and ``T_tool_object`` (4, 4)."""
        return self.object_poses(self._check_q(q)[None], self._single_pose(T_tool_object))[0]

    def object_jacobian(self, q: npt.ArrayLike, T_tool_object: npt.ArrayLike) -> Array:
        """Object Jacobian (6, 6) for ``q`` (6,) [rad] (see :meth:`object_jacobians`)."""
        return self.object_jacobians(self._check_q(q)[None], self._single_pose(T_tool_object))[0]

    def _single_pose(self, T: npt.ArrayLike) -> Array:
        Ta = np.asarray(T, dtype=np.float64)
        if Ta.shape != (4, 4):
            raise InvalidInputError("T_tool_object", f"expected shape (4, 4), got {Ta.shape}")
        return Ta

    def flange_targets(self, T_world_object: npt.ArrayLike, T_tool_object: npt.ArrayLike) -> Array:
        """``T_base_flange`` (n, 4, 4) that puts the object at ``T_world_object`` (4, 4) or (n, 4, 4).

        ``T_base_flange = T_world_base⁻¹ · T_world_object · T_tool_object⁻¹ · T_flange_tool⁻¹``.
        """
        T_wo = _rigid_poses_fast(T_world_object, "T_world_object")
        T_wo = T_wo[None] if T_wo.ndim == 2 else T_wo
        T_to = _rigid_poses_fast(T_tool_object, "T_tool_object", T_wo.shape[0])
        return self._flange_targets(T_wo, T_to)

    def _flange_targets(self, T_world_object: Array, T_tool_object: Array) -> Array:
        """:meth:`flange_targets` of rigid poses (4, 4) or (n, 4, 4) each (the same n when both are stacks),
        unchecked: one :func:`~robots.kinematics.flange_targets.flange_targets_kernel` pass, the composition
        :func:`ik_arms_indexed` uses too (the same numbers, bit for bit)."""
        T_wo = as_kernel_array(T_world_object.reshape(-1, 4, 4))
        T_of = as_kernel_array(self._object_flange(T_tool_object).reshape(-1, 4, 4))
        n = max(T_wo.shape[0], T_of.shape[0])
        rows = np.arange(n, dtype=np.int64)
        out = np.empty((n, 4, 4))
        flange_targets_kernel(
            as_kernel_array(self._T_base_world[None]),
            np.zeros(n, dtype=np.int64),
            T_wo,
            rows if T_wo.shape[0] == n else np.zeros(n, dtype=np.int64),
            T_of,
            rows if T_of.shape[0] == n else np.zeros(n, dtype=np.int64),
            out,
        )
        return out

    # ------------------------------------------------------------------------------------------------------
    # inverse kinematics (closed form, robots.kinematics.opw_inverse_kinematics; its numba kernels)

    def _check_opw_parameters(self) -> str | None:
        """Why the OPW parameters do not describe this URDF (None when they do): FK of both at fixed q."""
        Q = np.array(
            [[0.0] * 6, [0.3, -0.5, 0.8, -1.2, 0.7, 2.0], [-2.0, 1.1, -1.7, 2.5, -1.4, -0.6]],
            dtype=np.float64,
        )
        T_base_flange = pose_inverse(self.T_world_base) @ self.flange_poses(Q)
        err = np.abs(forward_kinematics_opw(Q, self.opw_params) - T_base_flange).max()
        if err > 1e-9:
            logger.warning("arm %s: OPW parameters do not match the URDF (%.3g), no IK", self.robot_id, err)
            return f"OPW parameters do not match the URDF's kinematics (FK differs by {err:.3g})"
        return None

    def ik_all(
        self, T_world_object: npt.ArrayLike, T_tool_object: npt.ArrayLike, *, validate: bool = True
    ) -> OpwSolutions:
        """Every IK branch within limits that puts the object at ``T_world_object`` (4, 4) or (n, 4, 4).

        ``T_tool_object`` (4, 4) or (n, 4, 4). Returns ``OpwSolutions(q (n, 8, 6) [rad], valid (n, 8))``;
        joints wrapped into [q_lower, q_upper] by ±2π, out-of-limit branches invalid (NaN).
        Raises ModelError when the OPW parameters do not describe this arm's URDF.
        ``validate=False`` skips the rigid-pose checks of the inputs (the caller built them: the per-cycle
        evaluator's hot path); the solutions are still checked by their own forward kinematics.

        One kernel pass (``opw_inverse_kinematics_within_limits``): the same numbers as
        ``solutions_within_limits(opw_inverse_kinematics(...))``, for one pose as for many.
        """
        if self._ik_mismatch is not None:
            raise ModelError(self.robot_id, self._ik_mismatch)
        if validate:
            T_base_flange = checked_flange_poses(self.flange_targets(T_world_object, T_tool_object))
        else:
            T_base_flange = self._flange_targets(
                np.asarray(T_world_object, dtype=np.float64), np.asarray(T_tool_object, dtype=np.float64)
            )
        return opw_inverse_kinematics_within_limits(T_base_flange, self.opw_params, self.q_lower, self.q_upper)

    def ik(
        self,
        T_world_object: npt.ArrayLike,
        T_tool_object: npt.ArrayLike,
        q_ref: npt.ArrayLike,
        *,
        weights: npt.ArrayLike | None = None,
        validate: bool = True,
    ) -> IkSolution:
        """The IK branch within limits nearest ``q_ref`` (6,) or (n, 6) [rad] (weighted joint distance).

        Returns ``IkSolution(q (n, 6) [rad], reachable (n,), branch (n,))``; unreachable rows are NaN.
        ``validate=False``: see :meth:`ik_all`.
        """
        return nearest_solution(
            self.ik_all(T_world_object, T_tool_object, validate=validate), q_ref, weights=weights
        )

    def _object_flange(self, T_tool_object: Array) -> Array:
        """``pose_inverse(T_flange_tool @ T_tool_object)`` of (4, 4) or (n, 4, 4); up to 8 poses are cached by
        value (a cell has a few grasps: the command tick and the reach check pass the same ones each time)."""
        if T_tool_object.ndim != 2 and T_tool_object.shape[0] > 8:
            return pose_inverse(self.T_flange_tool @ T_tool_object)
        key = (T_tool_object.shape, T_tool_object.tobytes())
        T = self._object_flange_cache.get(key)
        if T is None:
            T = pose_inverse(self.T_flange_tool @ T_tool_object)
            T.flags.writeable = False
            if len(self._object_flange_cache) >= 64:
                self._object_flange_cache.clear()
            self._object_flange_cache[key] = T
        return T


def ik_arms(
    arms: Sequence[ArmModel],
    T_world_object: Sequence[Array],
    T_tool_object: Sequence[Array],
    q_ref: Sequence[Array],
) -> list[IkSolution]:
    """``arms[i].ik(T_world_object[i], T_tool_object[i], q_ref[i], validate=False)`` for every i, batched.

    ``T_world_object[i]``, ``T_tool_object[i]``: (n_i, 4, 4), row by row; ``q_ref[i]``: (6,) [rad]. Returns
    one :class:`IkSolution` (n_i rows) per arm. :func:`ik_arms_indexed` with every row its own object pose
    and grasp (see there).
    """
    rows = [np.arange(np.shape(T)[0], dtype=np.int64) for T in T_world_object]
    return ik_arms_indexed(arms, T_world_object, rows, T_tool_object, rows, q_ref)


def ik_arms_indexed(
    arms: Sequence[ArmModel],
    T_world_object: Sequence[Array],
    object_index: Sequence[npt.NDArray[np.int64]],
    T_tool_object: Sequence[Array],
    grasp_index: Sequence[npt.NDArray[np.int64]],
    q_ref: Sequence[Array],
) -> list[IkSolution]:
    """The batched IK of the per-cycle evaluator: row s of arm i puts the object at
    ``T_world_object[i][object_index[i][s]]`` held on the grasp ``T_tool_object[i][grasp_index[i][s]]``.

    The per-cycle evaluator's hot path (its inputs are rigid by construction and its indices in range:
    nothing is validated but ``q_ref``): arms of the same OPW parameters and joint limits (the cell's RX60s;
    their base poses differ) are solved in ONE closed-form call, each pose in its own arm's base frame
    (``T_base_flange = T_world_base⁻¹ · T_world_object · T_tool_object⁻¹ · T_flange_tool⁻¹``, composed by
    :func:`~robots.kinematics.flange_targets.flange_targets_kernel` from the few distinct object poses and
    grasps, without (n, 4, 4) broadcasts), then the limits and the nearest branch in one pass each (the
    branches' FK check only on those within the limits: ``opw_inverse_kinematics_within_limits``). The same
    numbers as the per-arm calls, pose by pose, to rounding.

    ``T_world_object[i]`` (m_i, 4, 4), ``object_index[i]`` (n_i,) int64 in [0, m_i), ``T_tool_object[i]``
    (g_i, 4, 4), ``grasp_index[i]`` (n_i,) int64 in [0, g_i), ``q_ref[i]`` (6,) [rad]. Returns one
    :class:`IkSolution` (n_i rows) per arm; an arm whose OPW parameters do not match its URDF raises
    ModelError as :meth:`ArmModel.ik` does; a non-finite ``q_ref`` InvalidJointInputError.
    """
    out: list[IkSolution | None] = [None] * len(arms)
    refs = [np.asarray(r, dtype=np.float64) for r in q_ref]
    for members, sol, base_idx, sizes in _solve_indexed_groups(
        arms, T_world_object, object_index, T_tool_object, grasp_index, refs
    ):
        refs_a = np.array([refs[i] for i in members], dtype=np.float64).reshape(len(members), 6)
        ik = nearest_solution_unchecked(sol, refs_a[base_idx])
        start = 0
        for i, n_i in zip(members, sizes, strict=True):
            out[i] = IkSolution(
                q=ik.q[start : start + n_i],
                reachable=ik.reachable[start : start + n_i],
                branch=ik.branch[start : start + n_i],
            )
            start += n_i
    return [s for s in out if s is not None]


def ik_arms_indexed_all(
    arms: Sequence[ArmModel],
    T_world_object: Sequence[Array],
    object_index: Sequence[npt.NDArray[np.int64]],
    T_tool_object: Sequence[Array],
    grasp_index: Sequence[npt.NDArray[np.int64]],
) -> list[OpwSolutions]:
    """Every branch within limits of the rows of :func:`ik_arms_indexed` (same arguments but ``q_ref``):
    one ``OpwSolutions(q (n_i, 8, 6) [rad], valid (n_i, 8))`` per arm, for a caller that picks the branch
    itself (the per-cycle evaluator follows the branch each arm is on: robots.kinematics.ik_branch)."""
    out: list[OpwSolutions | None] = [None] * len(arms)
    for members, sol, _, sizes in _solve_indexed_groups(
        arms, T_world_object, object_index, T_tool_object, grasp_index
    ):
        start = 0
        for i, n_i in zip(members, sizes, strict=True):
            out[i] = OpwSolutions(q=sol.q[start : start + n_i], valid=sol.valid[start : start + n_i])
            start += n_i
    return [s for s in out if s is not None]


def _solve_indexed_groups(
    arms: Sequence[ArmModel],
    T_world_object: Sequence[Array],
    object_index: Sequence[npt.NDArray[np.int64]],
    T_tool_object: Sequence[Array],
    grasp_index: Sequence[npt.NDArray[np.int64]],
    q_ref: Sequence[Array] | None = None,
) -> list[tuple[list[int], OpwSolutions, npt.NDArray[np.int64], list[int]]]:
    """The arms grouped by OPW parameters and limits, each group's rows solved in one kernel call:
    (members, their rows' branches within limits (members' rows in order), each row's index into members,
    each member's row count). ``q_ref`` (when given) is checked finite first (InvalidJointInputError)."""
    groups: dict[int, list[int]] = {}
    for i, arm in enumerate(arms):
        if arm._ik_mismatch is not None:
            raise ModelError(arm.robot_id, arm._ik_mismatch)
        for members in groups.values():
            lead = arms[members[0]]
            if arm is lead or arm.ik_key == lead.ik_key:
                members.append(i)
                break
        else:
            groups[i] = [i]
    solved = []
    for members in groups.values():
        lead = arms[members[0]]
        sizes = [int(object_index[i].shape[0]) for i in members]
        n = sum(sizes)
        if q_ref is not None:
            refs_a = np.array([q_ref[i] for i in members], dtype=np.float64).reshape(len(members), 6)
            if not np.isfinite(refs_a).all():  # the robots' measured joints: a clear error, as nearest_solution
                raise InvalidJointInputError("q_ref has non-finite entries")
        T_bw = np.empty((len(members), 4, 4))
        base_idx = np.empty(n, dtype=np.int64)
        obj_idx = np.empty(n, dtype=np.int64)
        grasp_idx = np.empty(n, dtype=np.int64)
        T_wo_parts, T_of_parts = [], []
        start = m_off = g_off = 0
        for a, (i, n_i) in enumerate(zip(members, sizes, strict=True)):
            T_wo_i = np.asarray(T_world_object[i], dtype=np.float64).reshape(-1, 4, 4)
            T_of_i = arms[i]._object_flange(np.asarray(T_tool_object[i], dtype=np.float64).reshape(-1, 4, 4))
            T_bw[a] = arms[i]._T_base_world
            base_idx[start : start + n_i] = a
            obj_idx[start : start + n_i] = object_index[i]
            obj_idx[start : start + n_i] += m_off
            grasp_idx[start : start + n_i] = grasp_index[i]
            grasp_idx[start : start + n_i] += g_off
            T_wo_parts.append(T_wo_i)
            T_of_parts.append(T_of_i)
            start += n_i
            m_off += T_wo_i.shape[0]
            g_off += T_of_i.shape[0]
        T_bf = np.empty((n, 4, 4))
        flange_targets_kernel(
            T_bw,
            base_idx,
            as_kernel_array(np.concatenate(T_wo_parts)),
            obj_idx,
            as_kernel_array(np.concatenate(T_of_parts)),
            grasp_idx,
            T_bf,
        )
        sol = opw_inverse_kinematics_within_limits(T_bf, lead.opw_params, lead.q_lower, lead.q_upper)
        solved.append((members, sol, base_idx, sizes))
    return solved
