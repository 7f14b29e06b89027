"""The object's poses of one selection cycle: the k+1 means of §III-A and the samples of Ω(p_i) of §III-C.

Everything here depends on the object's predicted motion only, so it is computed once per cycle and shared by
every robot and grasp:

- :func:`cycle_means`: the predictor's k+1 points with point 0 where the object is now (d_0 = 0);
- :func:`sample_cycle`: the N samples of each Ω(p_i), i = 1..k (Eqs. (5)–(6)'s targets of step i−1), the M
  samples of Ω(p_i), i = 1..k−1 when M ≠ N (Eqs. (7)–(8)'s sources; when M = N the targets of step i−1 are the
  sources of step i), the unit source → target motions u of Eq. (4) and the singularity guard's core.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import CellConfig, DexterityConfig
from robots.geometry.se3_compiled import matrix_quaternion, pose_matrices
from robots.indices.dexterity_index import guard_core, step_directions
from robots.indices.distribution_sampling import sample_distribution
from robots.selection.selection_result import PredictedTrajectory

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def singularity_guard_mode(cell: CellConfig, override: str | None = None) -> str:
    """``"core"`` (default: the guard looks at the samples in the 68 % region of Ω, see
    robots.indices.dexterity_index) or ``"every_sample"`` (the paper's literal reading): ``override``, else
    ``method.dexterity.singularity_guard``."""
    mode = override if override is not None else cell.method.dexterity.singularity_guard
    if mode not in ("core", "every_sample"):
        raise ValueError(f"method.dexterity.singularity_guard must be 'core' or 'every_sample', got {mode!r}")
    return mode


@dataclass(frozen=True, slots=True)
class CycleMeans:
    """The predicted trajectory of a cycle, point 0 the object where it is now."""

    prediction: PredictedTrajectory
    """The predictor's k+1 points (§III-A) with point 0 replaced by the object now (d_0 = 0)."""
    T_world_means: Array
    """(k+1, 4, 4) the means p_0..p_k as poses of the object in the world; row 0 is exactly ``T_world_object``."""


def cycle_means(predicted: PredictedTrajectory, T_world_object: Array) -> CycleMeans:
    """``predicted`` (the predictor's k+1 points) with point 0 where the object is now, ``T_world_object``
    (4, 4): its position, its orientation (wxyz) and d_0 = 0."""
    std = predicted.std.copy()
    std[0] = 0.0  # point 0 is the object where it is now
    positions = predicted.positions.copy()
    quats = predicted.orientations_wxyz.copy()
    positions[0] = T_world_object[:3, 3]
    quats[0] = matrix_quaternion(T_world_object)
    T_means = pose_matrices(positions, quats)  # (k+1, 4, 4)
    T_means[0] = T_world_object
    prediction = dataclasses.replace(predicted, positions=positions, orientations_wxyz=quats, std=std)
    return CycleMeans(prediction=prediction, T_world_means=T_means)


@dataclass(frozen=True, slots=True)
class CycleSamples:
    """The sampled object poses of one cycle and what only depends on them (shared by every robot and grasp)."""

    tgt_T: Array
    """(k, N, 4, 4) T_world_object of the N samples of Ω(p_i), i = 1..k (Eq. (5)'s targets of step i−1)."""
    tgt_densities: Array
    """(k, N) their densities P (Eq. (5))."""
    src_T: Array | None
    """(k−1, M, 4, 4) T_world_object of the samples of Ω(p_i), i = 1..k−1, when M ≠ N (Eq. (7)); None when the
    targets serve."""
    src_densities: Array
    """(k, M) the sources' densities: step 0 one sample (the current pose, density 1) padded with zeros."""
    u: Array
    """(k, M, N, m) unit motions (Δp [m], L·Δθ [m]) source → target, Eq. (4)."""
    moving: BoolArray
    """(k, M, N) the source → target motion is not zero (else Eq. (4) has no direction: σ_min)."""
    next_std: Array
    """(k, 6) d_{i+1} (3 position [m], 3 orientation [rad]), for the horizon weights ω_i."""
    tgt_guard: BoolArray | None = None
    """(k, N) targets inside the singularity guard's core; None: all."""
    src_guard: BoolArray | None = None
    """(k, M) sources inside it (step 0: the current pose); None: all."""

    def ik_poses(self) -> Array:
        """(P, 4, 4) T_world_object of every sample (the targets, then the sources when M ≠ N): the stage-B IK
        targets, the same for every candidate."""
        blocks = [self.tgt_T.reshape(-1, 4, 4)]
        if self.src_T is not None:
            blocks.append(self.src_T.reshape(-1, 4, 4))
        return np.concatenate(blocks)


def sample_cycle(means: CycleMeans, dexterity: DexterityConfig, *, guard_core_only: bool) -> CycleSamples:
    """N = ``samples_next`` samples of each Ω(p_i), i = 1..k (M = ``samples_current`` more when M ≠ N), and
    the source → target directions of Eq. (4). ``guard_core_only``: the singularity guard looks at the samples
    in the core of Ω (robots.indices.dexterity_index.guard_core), else at every sample."""
    pred = means.prediction
    positions, quats, std = pred.positions, pred.orientations_wxyz, pred.std
    d = dexterity
    k, N, M = positions.shape[0] - 1, d.samples_next, d.samples_current
    c = d.coverage_sigmas
    tgt = sample_distribution(positions[1:], quats[1:], std[1:], N, coverage_sigmas=c, validate=False)
    tgt_guard = guard_core(tgt.offsets, std[1:], validate=False) if guard_core_only else None
    if M == N:
        src_T = None
        src_pos, src_quat, src_dens = tgt.positions[:-1], tgt.quaternions[:-1], tgt.densities[:-1]
        src_core = None if tgt_guard is None else tgt_guard[:-1]
    else:
        src = sample_distribution(positions[1:k], quats[1:k], std[1:k], M, coverage_sigmas=c, validate=False)
        src_T = src.poses
        src_pos, src_quat, src_dens = src.positions, src.quaternions, src.densities
        src_core = guard_core(src.offsets, std[1:k], validate=False) if guard_core_only else None
    src_guard = None
    if src_core is not None:
        g0 = np.zeros((1, M), dtype=bool)
        g0[0, 0] = True  # the current pose
        src_guard = np.concatenate([g0, src_core], axis=0)
    # step 0: the current pose alone (padded to M with zero-density copies, masked as invalid)
    pos0 = np.broadcast_to(means.T_world_means[0, :3, 3], (1, M, 3))
    quat0 = np.broadcast_to(quats[0], (1, M, 4))
    dens0 = np.zeros((1, M))
    dens0[0, 0] = 1.0
    src_positions = np.concatenate([pos0, src_pos], axis=0)
    src_quats = np.concatenate([quat0, src_quat], axis=0)
    u, moving = step_directions(
        src_positions,
        src_quats,
        tgt.positions,
        tgt.quaternions,
        L=d.characteristic_length,
        translation_only=d.translation_only,
    )
    return CycleSamples(
        tgt_T=tgt.poses,
        tgt_densities=tgt.densities,
        src_T=src_T,
        src_densities=np.concatenate([dens0, src_dens], axis=0),
        u=u,
        moving=moving,
        next_std=std[1:],
        tgt_guard=tgt_guard,
        src_guard=src_guard,
    )
