"""Batched forward kinematics and point Jacobians of a serial chain of revolute joints (numpy + numba).

The fixed joint placements and the joint axes are read once from a pinocchio model; afterwards thousands of
configurations are evaluated per call without a Python loop over samples (pinocchio's functions take one
configuration per call; see ``benchmarks/bench_kinematics.py`` for the comparison).

For joint ``i`` with parent ``i − 1`` (pinocchio's ``oMi``)::

    R_world_i = R_world_{i−1} · A_i · Rot(a_i, q_i),    p_world_i = p_world_{i−1} + R_world_{i−1} · t_i

with ``(A_i, t_i)`` the fixed placement of joint ``i`` in its parent's frame (pinocchio
``jointPlacements[i]``) and ``a_i`` the unit axis in the joint frame. With a constant rotation ``P_i``
that maps z onto ``a_i``,
``Rot(a_i, q) = P_i · Rz(q) · P_iᵀ``; the chain is propagated in the "axis frames" ``G_i = R_world_i · P_i``:

    G_i = G_{i−1} · C_i · Rz(q_i),    C_i = P_{i−1}ᵀ · A_i · P_i  (constant, P_0 = I)

so each joint costs one constant 3×3 product and a mix of two columns by ``cos q``, ``sin q``; the world
axis of joint ``i`` is the third column of ``G_i``. The forward pass and the point Jacobians are compiled
loops over the samples (:mod:`robots.kinematics.chain_kernels`); pinocchio is the independent reference the
tests compare against.

Internally arrays are "structure of arrays" with the sample axis last (contiguous per component):
``G`` (n_joints, 3 columns, 3 components, n), ``p`` (n_joints, 3, n). Public results are (n, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from robots.errors import InvalidInputError
from robots.kernel_arrays import as_kernel_array, as_kernel_indices
from robots.kinematics.chain_kernels import chain_forward_kernel, point_jacobians_kernel, point_on_last_kernel
from robots.kinematics.joint_points import points_on_joints_kernel

Array = npt.NDArray[np.float64]


def _rotation_z_to(axis: Array) -> Array:
    """A rotation (3, 3) whose third column is the unit ``axis`` (3,) (``P · e_z = axis``)."""
    z = axis / np.linalg.norm(axis)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]  # the basis vector least aligned with z
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    P = np.column_stack([x, y, z])
    # exact for the common aligned axes (0/±1 entries), so that results match pinocchio to the last bits
    return np.where(np.abs(P) < 1e-15, 0.0, P)


def _times_const(G: Array, M: Array) -> Array:
    """SoA rotation(s) ``G · M``: ``G`` (3 cols, 3, n), ``M`` (3, 3) constant -> (3 cols, 3, n)."""
    # column j of G·M = Σ_k G[:, k]·M[k, j]: one GEMM (3, 3) @ (3, 3n)
    return (M.T @ G.reshape(3, -1)).reshape(G.shape)


def _times_each(G: Array, M: Array) -> Array:
    """SoA rotations ``G · M_s`` with one ``M`` per sample: ``G`` (3, 3, n), ``M`` (n, 3, 3) -> (3, 3, n)."""
    out = np.empty_like(G)
    for j in range(3):
        out[j] = G[0] * M[:, 0, j] + G[1] * M[:, 1, j] + G[2] * M[:, 2, j]
    return out


@dataclass(frozen=True)
class ChainFrames:
    """Joint frames of ``n`` configurations (SoA, sample axis last) from :meth:`SerialChain.forward`."""

    G: Array
    """(n_joints, 3, 3, n): axis frames ``R_world_i · P_i`` by column; ``G[i, 2]`` is joint i's world axis."""
    p: Array
    """(n_joints, 3, n): world origins of the joint frames [m]."""

    @property
    def n(self) -> int:
        return int(self.p.shape[-1])


class SerialChain:
    """A chain of ``n_joints`` revolute joints, joint ``i`` the child of ``i − 1``, the first on the world.

    ``R_parent_joint`` (n_joints, 3, 3), ``p_parent_joint`` (n_joints, 3) [m]: the placement of each joint in
    its parent's frame at ``q = 0``; ``axis`` (n_joints, 3): unit rotation axis in the joint's own frame.
    """

    def __init__(self, R_parent_joint: npt.ArrayLike, p_parent_joint: npt.ArrayLike, axis: npt.ArrayLike):
        self.R_parent_joint = np.array(R_parent_joint, dtype=np.float64)
        self.p_parent_joint = np.array(p_parent_joint, dtype=np.float64)
        self.axis = np.array(axis, dtype=np.float64)
        m = self.axis.shape[0]
        if self.R_parent_joint.shape != (m, 3, 3) or self.p_parent_joint.shape != (m, 3):
            raise ValueError("R_parent_joint (m, 3, 3), p_parent_joint (m, 3) and axis (m, 3) must agree")
        if not np.allclose(np.linalg.norm(self.axis, axis=1), 1.0, atol=1e-12):
            raise ValueError("joint axes must be unit vectors")
        self.n_joints = m
        self.P = np.stack([_rotation_z_to(a) for a in self.axis])
        """(n_joints, 3, 3): constant rotation mapping z onto each joint's axis."""
        P_prev = np.concatenate([np.eye(3)[None], self.P[:-1]])
        # C_i = P_{i−1}ᵀ · A_i · P_i ;  u_i = P_{i−1}ᵀ · t_i (offset of joint i in the parent's axis frame)
        self._C = np.swapaxes(P_prev, 1, 2) @ self.R_parent_joint @ self.P
        self._u = np.einsum("mji,mj->mi", P_prev, self.p_parent_joint)
        for arr in (self.R_parent_joint, self.p_parent_joint, self.axis, self.P, self._C, self._u):
            arr.flags.writeable = False
        self._P_kernel = (
            self.P.copy()
        )  # writable twin for the points kernel (one numba signature, see joint_points)

    @classmethod
    def from_pinocchio(cls, model: pin.Model) -> SerialChain:
        """Read placements and axes of a pinocchio model whose joints 1..njoints−1 form a revolute chain.

        Raises ``ValueError`` when the model is not a serial chain of 1-dof revolute joints.
        """
        R, p, axes = [], [], []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            if model.parents[i] != i - 1:
                raise ValueError(f"joint {model.names[i]!r} is not a child of the previous joint")
            if joint.nq != 1 or joint.nv != 1 or joint.idx_q != i - 1:
                raise ValueError(f"joint {model.names[i]!r} is not a 1-dof joint in chain order")
            data = joint.createData()
            joint.calc(data, np.zeros(model.nq))
            S = np.asarray(data.S, dtype=np.float64).ravel()  # motion subspace (6,): linear, angular
            if np.linalg.norm(S[:3]) > 1e-12 or abs(np.linalg.norm(S[3:]) - 1.0) > 1e-12:
                raise ValueError(f"joint {model.names[i]!r} is not revolute (motion subspace {S})")
            M = model.jointPlacements[i]
            R.append(M.rotation.copy())
            p.append(M.translation.copy())
            axes.append(S[3:])
        return cls(R, p, axes)

    def check_configurations(self, Q: npt.ArrayLike, *, name: str = "Q") -> Array:
        """``Q`` as a float (n, n_joints) array; a single (n_joints,) becomes (1, n_joints).

        Raises :class:`robots.errors.InvalidInputError` on a wrong shape or a non-finite value.
        """
        Qa = np.asarray(Q, dtype=np.float64)
        if Qa.ndim == 1:
            Qa = Qa[None, :]
        if Qa.ndim != 2 or Qa.shape[1] != self.n_joints:
            raise InvalidInputError(name, f"expected shape (n, {self.n_joints}), got {np.shape(Q)}")
        if not np.isfinite(Qa).all():
            raise InvalidInputError(name, "joint values must be finite")
        return Qa

    def forward(self, Q: npt.ArrayLike) -> ChainFrames:
        """Joint frames for ``Q`` (n, n_joints) [rad] (checked by :meth:`check_configurations`).

        One compiled loop over the samples (:func:`robots.kinematics.chain_kernels.chain_forward_kernel`)."""
        Qa = as_kernel_array(self.check_configurations(Q))
        n, m = Qa.shape[0], self.n_joints
        G = np.empty((m, 3, 3, n))
        p = np.empty((m, 3, n))
        chain_forward_kernel(self._C, self._u, self.p_parent_joint[0], Qa, G, p)
        return ChainFrames(G, p)

    def joint_rotation(self, frames: ChainFrames, i: int) -> Array:
        """SoA world rotation (3 cols, 3, n) of joint ``i``: ``R_world_i = G_i · P_iᵀ``."""
        return _times_const(frames.G[i], self.P[i].T)

    def frame_on_last(self, frames: ChainFrames, T_last_x: Array) -> tuple[Array, Array]:
        """SoA world rotation (3 cols, 3, n) and origin (3, n) of a frame ``x`` fixed to the last joint.

        ``T_last_x`` (4, 4), or (n, 4, 4) one per sample: the frame's pose in the last joint's frame.
        """
        i = self.n_joints - 1
        G = frames.G[i]
        Pt = self.P[i].T
        p = np.empty((3, frames.n))
        if T_last_x.ndim == 2:
            R = _times_const(G, Pt @ T_last_x[:3, :3])
            v = np.ascontiguousarray(T_last_x[None, :3, 3] @ self.P[i])  # (1, 3) = Pᵀ·t
            point_on_last_kernel(G, frames.p[i], v, np.zeros(frames.n, dtype=np.int64), p)
            return R, p
        D = Pt @ T_last_x[:, :3, :3]  # (n, 3, 3)
        v = np.ascontiguousarray(T_last_x[:, :3, 3] @ self.P[i])  # (n, 3) = Pᵀ·t per sample
        R = _times_each(G, D)
        point_on_last_kernel(G, frames.p[i], v, np.arange(frames.n, dtype=np.int64), p)
        return R, p

    def points_on_joints(self, frames: ChainFrames, joints: npt.NDArray[np.intp], local: Array) -> Array:
        """World points (n, k, e, 3) of points fixed to joints.

        ``joints`` (k,) chain indices (−1: fixed in the world, the point copied as is); ``local`` (k, e, 3)
        [m], row ``k`` in joint ``joints[k]``'s frame. Compiled: :mod:`robots.kinematics.joint_points`.
        """
        local = as_kernel_array(local)
        joints_k = as_kernel_indices(joints)
        if local.ndim != 3 or local.shape[2] != 3 or joints_k.shape != local.shape[:1]:
            raise ValueError(f"joints (k,) and local (k, e, 3) expected, got {joints_k.shape} and {local.shape}")
        if joints_k.size and (joints_k.min() < -1 or joints_k.max() >= self.n_joints):
            raise ValueError(f"joint indices must be in [-1, {self.n_joints}), got {joints_k}")
        out = np.empty((frames.n, local.shape[0], local.shape[1], 3))
        points_on_joints_kernel(
            as_kernel_array(frames.G), as_kernel_array(frames.p), self._P_kernel, joints_k, local, out
        )
        return out

    def point_jacobians(self, frames: ChainFrames, point: Array) -> Array:
        """Jacobians (n, 6, n_joints) of a point rigidly attached to the last joint, ``point`` SoA (3, n) [m].

        Rows: linear velocity of the point [m/s per rad/s], then angular velocity [rad/s per rad/s], both in
        world axes (pinocchio ``LOCAL_WORLD_ALIGNED`` at the point). Column ``i``:
        ``(z_i × (p_point − p_i), z_i)`` with ``z_i`` the world axis and ``p_i`` the origin of joint ``i``.
        """
        J = np.empty((frames.n, 6, self.n_joints))
        point_jacobians_kernel(frames.G, frames.p, as_kernel_array(point), J)
        return J
