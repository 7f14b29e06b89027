"""§B, Eqs. (1)–(2): RJ of every candidate from its joints along the predicted means.

The joints θ_t (t = 0..k, robots.selection.candidate_ik) are scored against the arm's limits tightened by the
learnt joint deviations d'_t (robots.prediction.prediction_deviation): θ'min,t = θmin + d'_t,
θ'max,t = θmax − d'_t; a point without IK scores 0 (robots.indices.joint_limit_index). One call per group of
robots with the same joint limits; the numbers are those of one robot at a time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robots.indices.joint_limit_index import weighted_joint_limit_index_batch
from robots.kinematics.arm_model import ArmModel
from robots.selection.candidate_ik import CandidateIk

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CandidateJointLimits:
    """One robot's C candidates after §B."""

    J_bar: Array
    """(C, 6) J̄_eval per joint (Eq. (2): the weighted mean of Eq. (1) over t = 0..k)."""
    RJ: Array
    """(C,) RJ = Π_joints J̄_eval ∈ [0, 1]."""


def joint_limit_indices(
    cands: Sequence[CandidateIk], arms: Sequence[ArmModel], d_prime: Array, *, b: float
) -> list[CandidateJointLimits]:
    """Eqs. (1)–(2) for every robot's candidates: ``cands[i]`` on ``arms[i]``, ``d_prime`` (k+1, 6) [rad] the
    joint deviations d'_t, ``b`` ≥ 1 Eq. (1)'s shape parameter."""
    out: list[CandidateJointLimits | None] = [None] * len(cands)
    for members in _groups(len(arms), lambda i, j: _same_limits(arms[i], arms[j])):
        J_bar_g, RJ_g = weighted_joint_limit_index_batch(
            np.concatenate([cands[i].theta_means for i in members]),
            arms[members[0]].q_lower,
            arms[members[0]].q_upper,
            d_prime,
            b=b,
        )
        start = 0
        for i in members:
            n_i = cands[i].theta_means.shape[0]
            out[i] = CandidateJointLimits(J_bar=J_bar_g[start : start + n_i], RJ=RJ_g[start : start + n_i])
            start += n_i
    return [x for x in out if x is not None]


def _groups(n: int, same: Callable[[int, int], bool]) -> list[list[int]]:
    """Indices 0..n−1 grouped (in order) by ``same(i, first of the group)``."""
    groups: list[list[int]] = []
    for i in range(n):
        for g in groups:
            if same(i, g[0]):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def _same_limits(a: ArmModel, b: ArmModel) -> bool:
    return a is b or a.ik_key[1:] == b.ik_key[1:]  # the joint limits' bytes (ArmModel.ik_key)
