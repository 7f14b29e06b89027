"""Batched predictive dexterity (Eqs. 5–8) vs. the plain per-sample loop, at the cycle's size.

12 candidates (2 robots × 6 grasps), k = 5 steps, N = M = 16 samples, random Jacobians of the right shapes.
Run: ``python -m benchmarks.bench_indices``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from robots.compiled import warm_up
from robots.geometry.se3 import quat_exp
from robots.indices.distribution_sampling import sample_distribution
from tests.reference.dexterity_index_reference import (
    DexterityStep,
    dexterity_index,
    dexterity_index_reference,
    guard_sigma_min,
)

C, K, N, M = 12, 5, 16, 16
L = 0.3
STD = np.array([0.004, 0.004, 0.004, 0.02, 0.02, 0.02])


def make_steps(seed: int = 0) -> list[DexterityStep]:
    rng = np.random.default_rng(seed)
    positions = np.array([0.4, 0.0, 0.3]) + np.arange(K + 1)[:, None] * np.array([0.01, 0.005, 0.0])
    quats = quat_exp(np.arange(K + 1)[:, None] * np.array([0.0, 0.02, 0.01]))
    steps = []
    for i in range(K):
        Mi = 1 if i == 0 else M
        if i == 0:
            cur_pos, cur_q, cur_P = positions[:1], quats[:1], np.ones(1)
        else:
            cur = sample_distribution(positions[i], quats[i], STD * i, Mi, coverage_sigmas=2.0)
            cur_pos, cur_q, cur_P = cur.positions, cur.quaternions, cur.densities
        nxt = sample_distribution(positions[i + 1], quats[i + 1], STD * (i + 1), N, coverage_sigmas=2.0)
        J_next = rng.normal(scale=0.5, size=(C, N, 6, 6))
        steps.append(
            DexterityStep(
                jacobians=rng.normal(scale=0.5, size=(C, Mi, 6, 6)),
                positions=cur_pos,
                quaternions=cur_q,
                densities=cur_P,
                valid=np.ones((C, Mi), bool),
                next_positions=nxt.positions,
                next_quaternions=nxt.quaternions,
                next_densities=nxt.densities,
                next_valid=np.ones((C, N), bool),
                next_sigma_min=guard_sigma_min(J_next, L=L),
                next_std=STD * (i + 1),
            )
        )
    return steps


def best_time(fn: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    warm_up()  # compile or load every kernel first: no timing includes a compilation
    steps = make_steps()
    kwargs = {"L": L, "psi_ref": 1.0, "sigma_threshold": 0.0}
    batched = dexterity_index(steps, **kwargs)  # type: ignore[arg-type]
    loop = dexterity_index_reference(steps, **kwargs)  # type: ignore[arg-type]
    max_diff = float(np.max(np.abs(batched.Phi - loop.Phi)))
    t_batched = best_time(lambda: dexterity_index(steps, **kwargs), 30)  # type: ignore[arg-type]
    t_loop = best_time(lambda: dexterity_index_reference(steps, **kwargs), 3)  # type: ignore[arg-type]
    pairs = C * (N + (K - 1) * M * N)
    print(f"dexterity Φ: C={C} candidates, k={K}, N=M={N}; {pairs} ψ evaluations per call")
    print(f"{'implementation':<16}{'time/call [ms]':>16}")
    print(f"{'batched':<16}{t_batched * 1e3:>16.2f}")
    print(f"{'plain loop':<16}{t_loop * 1e3:>16.2f}")
    print(f"ratio loop/batched: {t_loop / t_batched:.1f}x   max |ΔΦ| = {max_diff:.1e}")
    print("(selection period T_s = 144 ms; best of 30 / 3 runs)")


if __name__ == "__main__":
    main()
