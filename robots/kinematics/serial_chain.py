"""Batched forward kinematics and point Jacobians of a serial chain of revolute joints, in plain numpy.

The fixed joint placements and the joint axes are read once from a pinocchio model; afterwards thousands of
configurations are evaluated per call without a Python loop over samples (pinocchio's own functions take one
configuration per call, and their Python call overhead dominates at this size: see
``benchmarks/bench_kinematics.py``).

For joint ``i`` with parent ``i − 1`` (pinocchio's convention, ``oMi``)::

    T_world_joint_i = T_world_joint_{i−1} · M_i · Rot(a_i, q_i)

with ``M_i`` the fixed placement of joint ``i`` in its parent's frame (pinocchio ``jointPlacements[i]``) and
``a_i`` the unit axis in the joint frame. ``Rot`` by Rodrigues' formula, ``K`` the cross-product matrix of
``a_i``: ``Rot = I + sin(q)·K + (1 − cos(q))·K²``, so
``R_M·Rot = R_M + sin(q)·(R_M·K) + (1 − cos(q))·(R_M·K²)`` with the three constant matrices precomputed.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from robots.errors import InvalidInputError

Array = npt.NDArray[np.float64]


def _skew(v: Array) -> Array:
    """Cross-product matrix (3, 3) of a vector (3,): ``skew(v) @ w = v × w``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class SerialChain:
    """A chain of ``n_joints`` revolute joints, joint ``i`` the child of ``i − 1``, the first on the world.

    Attributes are read-only arrays:

    - ``R_parent_joint`` (n_joints, 3, 3), ``p_parent_joint`` (n_joints, 3) [m]: ``M_i`` at ``q_i = 0``.
    - ``axis`` (n_joints, 3): unit rotation axis of each joint in its own frame.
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
        K = np.stack([_skew(a) for a in self.axis])
        # R_M·Rot(a, q) = A + sin(q)·B + (1 − cos(q))·C
        self._A = self.R_parent_joint.copy()
        self._B = self.R_parent_joint @ K
        self._C = self.R_parent_joint @ K @ K
        for arr in (self.R_parent_joint, self.p_parent_joint, self.axis, self._A, self._B, self._C):
            arr.flags.writeable = False

    @classmethod
    def from_pinocchio(cls, model: pin.Model) -> SerialChain:
        """Read placements and axes of a pinocchio model whose joints 1..njoints−1 form a revolute chain.

        Raises ``ValueError`` when the model is not a serial chain of 1-dof revolute joints (the placements
        are then meaningless for this formula).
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

    def joint_frames(self, Q: npt.ArrayLike) -> tuple[Array, Array]:
        """World rotations (n, n_joints, 3, 3) and origins (n, n_joints, 3) [m] of every joint frame.

        ``Q`` (n, n_joints) [rad]. Equal to pinocchio's ``data.oMi[1:]`` after ``forwardKinematics``.
        """
        Qa = self.check_configurations(Q)
        n = Qa.shape[0]
        s = np.sin(Qa)[:, :, None, None]
        c1 = (1.0 - np.cos(Qa))[:, :, None, None]
        # local rotations of all joints at once: (n, m, 3, 3)
        R_local = self._A + s * self._B + c1 * self._C
        R = np.empty((n, self.n_joints, 3, 3))
        p = np.empty((n, self.n_joints, 3))
        R[:, 0] = R_local[:, 0]
        p[:, 0] = self.p_parent_joint[0]
        for i in range(1, self.n_joints):
            R_prev = R[:, i - 1]
            np.matmul(R_prev, R_local[:, i], out=R[:, i])
            p[:, i] = p[:, i - 1] + R_prev @ self.p_parent_joint[i]
        return R, p

    def world_axes(self, R: Array) -> Array:
        """World joint axes (n, n_joints, 3) from the joint rotations of :meth:`joint_frames`."""
        return np.einsum("nmij,mj->nmi", R, self.axis)

    def point_jacobians(self, R: Array, p: Array, points_world: Array) -> Array:
        """Jacobians (n, 6, n_joints) of points rigidly attached to the last joint.

        Rows: linear velocity of the point [m/s per rad/s], then angular velocity [rad/s per rad/s], both in
        world axes (pinocchio ``LOCAL_WORLD_ALIGNED`` at the point). Column ``i``:
        ``(z_i × (p_point − p_i), z_i)`` with ``z_i`` the world axis and ``p_i`` the origin of joint ``i``.

        ``R``, ``p`` from :meth:`joint_frames`; ``points_world`` (n, 3) [m].
        """
        z = self.world_axes(R)  # (n, m, 3)
        r = points_world[:, None, :] - p  # (n, m, 3)
        n = R.shape[0]
        J = np.empty((n, 6, self.n_joints))
        # z × r, written out (np.cross is slower on small trailing axes)
        J[:, 0, :] = z[..., 1] * r[..., 2] - z[..., 2] * r[..., 1]
        J[:, 1, :] = z[..., 2] * r[..., 0] - z[..., 0] * r[..., 2]
        J[:, 2, :] = z[..., 0] * r[..., 1] - z[..., 1] * r[..., 0]
        J[:, 3:, :] = np.swapaxes(z, 1, 2)
        return J
