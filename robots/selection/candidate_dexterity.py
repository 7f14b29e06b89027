"""§C, Eqs. (3)–(8): the predictive dexterity Φ of every candidate that reaches the object now.

One forward pass per robot (its C candidates now, its live candidates' P sample configurations from
robots.selection.candidate_ik, and the extra configurations the distances of §D need), one Gram/SVD
decomposition of every sampled scaled Jacobian J_s = diag(I3, L·I3)·J (robots.indices.gram_factors, reused
across steps when M = N), and one pass of Eqs. (4)–(8) with the singularity guard over every live candidate of
every robot (robots.indices.dexterity_kernel), each normalised by its arm's ψ_ref
(robots.selection.psi_reference). A candidate that does not reach the object now has Φ = 0 (φ = 0 at step 0,
Eq. (7)).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from config.schema import DexterityConfig
from robots.indices.dexterity_index import horizon_weights
from robots.indices.dexterity_kernel import dexterity_kernel
from robots.indices.gram_factors import scaled_gram_factors
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.serial_chain import ChainFrames
from robots.selection.candidate_ik import CandidateIk
from robots.selection.cycle_samples import CycleSamples

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class CandidateDexterity:
    """One robot's C candidates after §C, and the joint frames of its extra configurations."""

    Phi: Array
    """(C,) Φ of Eq. (8) in [0, 1]; 0 where the object is unreachable now."""
    singular: BoolArray
    """(C,) Φ = 0 because a sample in the guard's region has σ_min < σ_threshold."""
    J_now: Array
    """(C, 6, 6) the object Jacobian now (rows v then ω, world-aligned, at the object origin)."""
    extra_frames: ChainFrames
    """The joint frames of the ``extra`` configurations put through the same forward pass."""


def _stage(
    Phis: list[Array], singulars: list[BoolArray], J_nows: list[Array], extra_frames: list[ChainFrames]
) -> list[CandidateDexterity]:
    return [
        CandidateDexterity(Phi=p, singular=s, J_now=j, extra_frames=f)
        for p, s, j, f in zip(Phis, singulars, J_nows, extra_frames, strict=True)
    ]


def _frames_slice(frames: ChainFrames, start: int, stop: int) -> ChainFrames:
    """The joint frames of configurations ``start:stop`` of a forward pass."""
    return ChainFrames(frames.G[..., start:stop], frames.p[..., start:stop])


def candidate_dexterity(
    cands: Sequence[CandidateIk],
    arms: Mapping[str, ArmModel],
    extra: Sequence[Array],
    samples: CycleSamples,
    psi_ref: Mapping[str, float],
    dexterity: DexterityConfig,
) -> list[CandidateDexterity]:
    """Φ, the singularity flag and J_now of every robot's C candidates, one :class:`CandidateDexterity` each.

    ``cands[i]``: robot i's IK (its stage-A joints and its live candidates' stage-B joints). ``extra[i]``
    (e, 6) [rad]: more configurations of robot i put through the same forward pass; their joint frames are
    returned in :attr:`CandidateDexterity.extra_frames`. ``psi_ref``: ψ_ref [m/s per rad/s] by robot id.
    """
    d = dexterity
    k, N = samples.tgt_T.shape[0], samples.tgt_T.shape[1]
    arm_of = [arms[c.robot.robot_id] for c in cands]
    now = [(c.q_safe, c.live) for c in cands]
    reuse = samples.src_T is None  # M = N: the targets of step i−1 are the sources of step i
    Mn = samples.src_densities.shape[1]
    P = k * N + (0 if reuse else (k - 1) * Mn)  # the sample poses of CycleSamples.ik_poses (each live row)
    J_nows: list[Array] = []
    extra_frames: list[ChainFrames] = []
    idx: list[int] = []  # the robots with live candidates
    J_parts: list[Array] = []  # per live robot: its C candidates now, then its live ones' P samples
    ok_parts: list[BoolArray] = []
    for i, (Q_safe_a, live) in enumerate(now):
        C = Q_safe_a.shape[0]
        ik = cands[i].samples if live.size else None
        if ik is None:
            Q_all = np.concatenate([Q_safe_a[:, 0], extra[i]])
            n_J = C
            grasp = np.zeros(Q_all.shape[0], dtype=np.int64)
            grasp[:C] = np.arange(C)
        else:
            Cl = live.size
            ok = ik.reachable.reshape(Cl, P)
            Q_safe = np.where(ok[:, :, None], ik.q.reshape(Cl, P, 6), 0.0)
            Q_all = np.concatenate([Q_safe_a[:, 0], Q_safe.reshape(-1, 6), extra[i]])
            n_J = C + Cl * P
            grasp = np.zeros(Q_all.shape[0], dtype=np.int64)  # the extras' Jacobians are not used
            grasp[:C] = np.arange(C)
            grasp[C:n_J] = np.repeat(live, P)
        # one forward pass: the C candidates now, the live ones' P samples (their Jacobians), the extras
        frames = arm_of[i].chain_frames(Q_all)
        J = arm_of[i].object_jacobians_indexed(frames, cands[i].T_tool_object, grasp)
        extra_frames.append(_frames_slice(frames, n_J, frames.n))
        J_nows.append(J[:C])
        if ik is not None:
            idx.append(i)
            ok_now = np.zeros(C, dtype=bool)
            ok_now[live] = True
            J_parts.append(J[:n_J])
            ok_parts.append(np.concatenate([ok_now, ok.reshape(-1)]))
    Phis = [np.zeros(len(c.grasps)) for c in cands]
    singulars = [np.zeros(len(c.grasps), dtype=bool) for c in cands]
    if not idx:
        return _stage(Phis, singulars, J_nows, extra_frames)
    # the row of every source and target sample of every live candidate in the factor table: a step's
    # targets are the next step's sources when M = N; step 0's one source is the current pose
    C_l = [now[i][1].size for i in idx]
    Ct = sum(C_l)
    src_row = np.full((Ct, k, Mn), -1, dtype=np.int64)
    tgt_row = np.empty((Ct, k, N), dtype=np.int64)
    tgt_ok = np.empty((Ct, k, N), dtype=bool)
    start = base = 0
    for i, Cl, ok_i in zip(idx, C_l, ok_parts, strict=True):
        C = now[i][0].shape[0]
        samp = base + C + np.arange(Cl * P, dtype=np.int64).reshape(Cl, P)
        ok = ok_i[C:].reshape(Cl, P)
        tgt_row[start : start + Cl] = samp[:, : k * N].reshape(Cl, k, N)
        tgt_ok[start : start + Cl] = ok[:, : k * N].reshape(Cl, k, N)
        src_row[start : start + Cl, 0, 0] = base + now[i][1]
        if reuse:
            src, src_ok = tgt_row[start : start + Cl, : k - 1], tgt_ok[start : start + Cl, : k - 1]
        else:
            src = samp[:, k * N :].reshape(Cl, k - 1, Mn)
            src_ok = ok[:, k * N :].reshape(Cl, k - 1, Mn)
        src_row[start : start + Cl, 1:] = np.where(src_ok, src, -1)
        start += Cl
        base += ok_i.shape[0]
    ok_all = np.concatenate(ok_parts)
    # a source with a target at zero distance scores it with σ_min (Eq. (4), no direction): its SVD
    no_direction = ~samples.moving.all(axis=2)  # (k, M)
    svd_for = None
    if no_direction.any():
        svd_for = np.zeros(ok_all.shape[0], dtype=bool)
        rows = src_row[:, no_direction]
        svd_for[rows[rows >= 0]] = True
    L, tr = d.characteristic_length, d.translation_only
    f = scaled_gram_factors(
        np.concatenate(J_parts),
        ok_all,
        L=L,
        translation_only=tr,
        sigma_threshold=d.sigma_threshold,
        svd_for=svd_for,
    )
    psi_ref_rows = np.concatenate(
        [np.full(n, psi_ref[cands[i].robot.robot_id]) for i, n in zip(idx, C_l, strict=True)]
    )
    k_ones = np.ones((k, Mn), dtype=bool), np.ones((k, N), dtype=bool)
    Phi, singular = np.empty(Ct), np.empty(Ct, dtype=bool)
    dexterity_kernel(  # Eqs. (4)–(8) and the guard, every live candidate of every robot at once
        f.chol,
        f.svd_slot,
        f.U,
        f.sigma,
        f.below,
        src_row,
        tgt_ok,
        f.below[tgt_row] & tgt_ok,
        samples.u,
        samples.moving,
        samples.src_densities,
        samples.tgt_densities,
        k_ones[0] if samples.src_guard is None else samples.src_guard,
        k_ones[1] if samples.tgt_guard is None else samples.tgt_guard,
        psi_ref_rows,
        horizon_weights(samples.next_std, L=L, mode=d.horizon_weights, translation_only=tr),
        np.empty((Ct, k)),
        np.empty((Ct, k)),
        Phi,
        singular,
    )
    start = 0
    for i, n in zip(idx, C_l, strict=True):
        live = now[i][1]
        Phis[i][live] = Phi[start : start + n]
        singulars[i][live] = singular[start : start + n]
        start += n
    return _stage(Phis, singulars, J_nows, extra_frames)
