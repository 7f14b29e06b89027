"""The range Φ (Eqs. 3–8) really takes, against its documented "normalised to [0, 1]" (issue 11, item 9).

Φ is a weighted geometric mean of ψ(u)/ψ_ref (Eq. (4) along the predicted motions, averaged over Ω), with
ψ_ref the 95th percentile of σ_max of the arm's scaled object Jacobian (EQUATIONS.md §C). This prints:

1. the arm model's bound: ψ(u)/ψ_ref for random reachable configurations and random unit directions u of the
   scaled 6-D motion (Δp, L·Δθ), and for the same configurations along their best direction (σ_max/ψ_ref);
2. Φ of the evaluator on the shipped cells, over the benchmark rig's moving operator (every robot on every
   grasp it can take: the values an operator sees on the console).

    python -m benchmarks.bench_phi_range [--configurations 4000] [--cycles 40]

Not a timing: no host floor applies.
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.bench_selection_cycle import CycleRig
from config.loader import load_cell
from robots.geometry.se3 import pose_inverse
from robots.indices.manipulability import directional_manipulability, scaled_jacobian
from robots.kinematics.arm_model import ArmModel
from robots.kinematics.cube_grasps import object_grasps


def _percentiles(x: np.ndarray) -> str:
    p = np.percentile(x, [5, 50, 95, 99, 100])
    return "  ".join(f"{v:6.3f}" for v in p)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--configurations", type=int, default=4000)
    parser.add_argument("--cycles", type=int, default=40)
    args = parser.parse_args(argv)
    cell = load_cell("inspection")
    d = cell.method.dexterity
    print("columns: percentiles 5 / 50 / 95 / 99 / max")
    rig = CycleRig(cell, holding=False)
    arm: ArmModel = rig.arms["R1"]
    psi_ref = rig.ev.psi_ref("R1")
    rng = np.random.default_rng(3)
    Q = rng.uniform(arm.q_lower, arm.q_upper, size=(args.configurations, 6))
    T_to = pose_inverse(object_grasps(cell.object))[0]
    Js = scaled_jacobian(arm.object_jacobians(Q, T_to), d.characteristic_length)
    u = rng.normal(size=(args.configurations, 6))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    psi = np.array([float(directional_manipulability(J, v)[()]) for J, v in zip(Js, u, strict=True)])
    smax = np.linalg.svd(Js, compute_uv=False)[:, 0]
    print(f"RX60 model, ψ_ref = {psi_ref:.4f} m/s per rad/s ({d.psi_ref_percentile:g}th percentile of σ_max)")
    print(f"  ψ(u)/ψ_ref, random u      {_percentiles(psi / psi_ref)}")
    print(f"  σ_max/ψ_ref (best u)      {_percentiles(smax / psi_ref)}")
    for name, holding in (("inspection", True), ("inspection", False), ("pipe", True), ("pipe", False)):
        r = CycleRig(load_cell(name), holding=holding)
        phis = []
        for c in range(args.cycles):
            res = r.ev.evaluate(r.input(c))
            phis += [e.Phi for e in res.robots.values() if e.Phi > 0.0]
        label = f"{name}, {'holding' if holding else 'all grasps'}"
        print(f"Φ of the best grasps, {label:24s} {_percentiles(np.array(phis))}  ({len(phis)} values)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
