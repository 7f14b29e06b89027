"""ψ_ref of §C: the reference that normalises each Φ_{i,i+1} of Eq. (8) to [0, 1], a property of the arm model.

ψ_ref [m/s per rad/s] is the configured percentile of σ_max of the scaled object Jacobian J_s = diag(I3, L·I3)·J
over random configurations within the arm's limits (robots.indices.dexterity_index.psi_reference_from_jacobians),
with a fixed seed: the same arm model, grasp and options give the same ψ_ref, computed once per process.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from config.schema import DexterityConfig
from robots.indices.dexterity_index import psi_reference_from_jacobians
from robots.kinematics.arm_model import ArmModel

PSI_REF_SAMPLES = 4000
"""Random configurations used for ψ_ref (fixed seed: a property of the arm model, not of the run)."""
_PSI_REF_CACHE: dict[tuple[object, ...], float] = {}
"""ψ_ref by everything it depends on (kinematics with the base pose, limits, gripper, grasp, dexterity options)."""


def psi_reference(arm: ArmModel, T_tool_object: npt.NDArray[np.float64], dexterity: DexterityConfig) -> float:
    """ψ_ref [m/s per rad/s] of ``arm`` holding the object at ``T_tool_object`` (4, 4) (cached per process)."""
    d = dexterity
    key = (
        arm.model.name,
        tuple(np.asarray(pl.homogeneous).tobytes() for pl in arm.model.jointPlacements),
        arm.q_lower.tobytes(),
        arm.q_upper.tobytes(),
        arm.T_flange_tool.tobytes(),
        T_tool_object.tobytes(),
        d.characteristic_length,
        d.psi_ref_percentile,
        d.translation_only,
    )
    if key not in _PSI_REF_CACHE:  # the same arm model gives the same ψ_ref: computed once per process
        rng = np.random.default_rng(20090601)
        Q = rng.uniform(arm.q_lower, arm.q_upper, size=(PSI_REF_SAMPLES, 6))
        J = arm.object_jacobians(Q, T_tool_object)
        _PSI_REF_CACHE[key] = psi_reference_from_jacobians(
            J, d.characteristic_length, d.psi_ref_percentile, translation_only=d.translation_only
        )
    return _PSI_REF_CACHE[key]
