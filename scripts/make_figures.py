"""Figures for docs/: `python scripts/make_figures.py` (or `make figures`) writes every PNG.

One function per figure, each taking the output path and returning it; :func:`main` calls them all.
Matplotlib runs on the Agg backend (no display needed).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

REPO_DIR = Path(__file__).resolve().parent.parent
if str(REPO_DIR) not in sys.path:  # run as a plain script from anywhere
    sys.path.insert(0, str(REPO_DIR))

from config.loader import load_cell  # noqa: E402
from robots.geometry.se3 import (  # noqa: E402
    pose_inverse,
    pose_matrix,
    quat_exp,
)
from robots.indices.joint_limit_index import (  # noqa: E402
    joint_distance,
    joint_limit_evaluation,
    weighted_joint_limit_index_batch,
)
from robots.indices.manipulability import velocity_ellipsoid  # noqa: E402
from robots.kinematics.arm_model import ArmModel  # noqa: E402
from robots.kinematics.cube_grasps import object_grasps  # noqa: E402
from robots.kinematics.ik_branch import follow_branch, measured_branches  # noqa: E402
from robots.kinematics.ik_solution import OpwSolutions  # noqa: E402

DOCS_DIR = REPO_DIR / "docs"


def fig4_joint_limit_index(path: Path = DOCS_DIR / "fig4_joint_limit_index.png") -> Path:
    """Paper's Fig. 4: J_eval (Eq. 1) over a joint's range for b = 1, 2, 4, 8, and dist(θ)."""
    lower, upper = -2.8, 2.8  # J1 of the paper's table [rad]
    theta = np.linspace(lower - 0.2, upper + 0.2, 801)
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    ax.plot(theta, joint_distance(theta, lower, upper), "k--", lw=1.2, label="dist(θ)")
    for b in (1.0, 2.0, 4.0, 8.0):
        ax.plot(theta, joint_limit_evaluation(theta, lower, upper, b=b), lw=1.8, label=f"J_eval, b = {b:g}")
    for lim in (lower, upper):
        ax.axvline(lim, color="0.6", lw=0.8)
    ax.set_xlabel("θ [rad] (J1, limits ±2.8 rad)")
    ax.set_ylabel("index")
    ax.set_ylim(-0.03, 1.05)
    ax.set_title("Joint-limit evaluation, Eq. (1): ((1 − cos(π·dist(θ))) / 2)^(1/b)")
    ax.legend(loc="lower center", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _inspection_arm() -> tuple[ArmModel, np.ndarray, np.ndarray, np.ndarray, int]:
    """R1 of the inspection cell, its home joints, the object's start position and orientation, and the
    first grasp with which R1 reaches it (IK)."""
    cell = load_cell("inspection")
    robot = cell.robots[0]
    arm = ArmModel(robot, cell.gripper)
    T_tool_object = pose_inverse(object_grasps(cell.object))
    p0 = np.array(cell.object.initial_pose.position)
    q0 = np.array(cell.object.initial_pose.orientation)
    home = np.array(robot.home_q)
    for g in range(6):
        if arm.ik(pose_matrix(p0, q0), T_tool_object[g], home).reachable[0]:
            return arm, T_tool_object[g], p0, home, g
    raise RuntimeError("R1 reaches the cube with no grasp")


def _follow(
    arm: ArmModel, T_path: np.ndarray, T_tool_object: np.ndarray, q_start: np.ndarray, *, farthest: bool = False
) -> np.ndarray:
    """IK along a path (n, 4, 4) on ONE branch, as the arm moves (robots.kinematics.ik_branch.follow_branch):
    (n, 6) [rad], NaN from the first pose that branch cannot reach continuously (a joint limit, the edge of
    the workspace). The branch: at the first pose, the one nearest ``q_start`` (6,) [rad], or with
    ``farthest`` the one that follows the path farthest (ties: nearest ``q_start``).

    A nearest-branch IK pose by pose would jump to another branch where the arm's own runs out (an elbow or
    wrist flip), which no arm can do while it follows the path: Fig. 6's kink at y ≈ 0.195 was one.
    """
    n = T_path.shape[0]
    sol = arm.ik_all(T_path, np.broadcast_to(T_tool_object, (n, 4, 4)))
    first = OpwSolutions(q=sol.q[:1], valid=sol.valid[:1])
    options = np.flatnonzero(sol.valid[0]) if farthest else measured_branches(first, q_start)
    best: tuple[int, float, np.ndarray] | None = None
    for b in (int(x) for x in options if x >= 0):
        path = follow_branch(sol, b, sol.q[0, b])
        reach, dist = int(path.reachable.sum()), float(np.sum((sol.q[0, b] - q_start) ** 2))
        if best is None or reach > best[0] or (reach == best[0] and dist < best[1]):
            best = (reach, dist, path.q)
    return best[2] if best is not None else np.full((n, 6), np.nan)


def fig5_joint_limits_along_trajectory(
    path: Path = DOCS_DIR / "fig5_joint_limits_along_trajectory.png", *, k: int = 5, b: float = 4.0
) -> Path:
    """Paper's Fig. 5: RX60 joint positions, per-joint J̄_eval (Eq. 2) and RJ along a polynomial trajectory.

    The object (held by R1 of the inspection cell) follows a cubic polynomial in position while turning
    about the world z axis; the joints come from ArmModel's IK on the branch of the arm's start (nearest its
    home joints), followed continuously (:func:`_follow`). At each point J̄_eval averages Eq. (1) over that
    point and the next k ones with w_t = 1/(t+1) (d' = 0); a point past the end of the branch scores 0.
    """
    arm, T_to, p0, home, _g = _inspection_arm()
    n = 121
    s = np.linspace(0.0, 1.0, n)
    duration = 12.0  # [s]
    # p(s) = p0 + a·s + c·s²·(3 − 2s): a polynomial sweep forward, sideways and down
    a = np.array([0.06, 0.0, 0.0])
    c = np.array([0.0, 0.07, -0.08])
    pos = p0 + np.outer(s, a) + np.outer(s**2 * (3.0 - 2.0 * s), c)
    quat = quat_exp(np.outer(0.95 * s**2, [0.0, 0.0, 1.0]))  # up to 0.95 rad about z: J6 nears its limit
    Q = _follow(arm, pose_matrix(pos, quat), T_to, home)
    idx = np.clip(np.arange(n)[:, None] + np.arange(k + 1)[None, :], 0, n - 1)
    theta = Q[idx]  # (n, k+1, 6): each point and the next k
    J_bar, RJ = weighted_joint_limit_index_batch(theta, arm.q_lower, arm.q_upper, np.zeros(6), b=b)
    t = s * duration
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0), dpi=120, sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(6):
        axes[0].plot(t, Q[:, j], color=colours[j], lw=1.6, label=f"J{j + 1}")
        axes[1].plot(t, J_bar[:, j], color=colours[j], lw=1.6, label=f"J{j + 1}")
    axes[0].set_ylabel("joint position [rad]")
    axes[0].set_title("RX60 (R1, inspection cell) along a polynomial object trajectory")
    axes[0].legend(ncol=6, fontsize=8, loc="upper left")
    axes[1].set_ylabel("J̄_eval, Eq. (2)")
    axes[1].set_ylim(-0.03, 1.05)
    axes[2].plot(t, RJ, "k", lw=2.0)
    axes[2].set_ylabel("RJ = Π J̄_eval")
    axes[2].set_ylim(-0.03, 1.05)
    axes[2].set_xlabel(f"time [s] (b = {b:g}, horizon k = {k})")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def fig6_manipulability_ellipsoid(
    path: Path = DOCS_DIR / "fig6_manipulability_ellipsoid.png", *, points: int = 6
) -> Path:
    """Paper's Fig. 6: the translational manipulability ellipsoid shrinking toward a singularity.

    R1 of the inspection cell carries the object along a straight line away from its base (+y), stretching
    the arm out toward the elbow singularity at the edge of its reach, on ONE IK branch: the one that follows
    the line farthest (the wrist-flipped twin of the branch nearest its home joints, whose J6 reaches its
    +3.1 rad limit at y ≈ 0.195: there a nearest-branch IK flipped the elbow, the old figure's kink). At
    ``points`` poses the ellipsoid of the object Jacobian's linear rows is drawn: axes from its SVD, radii the
    singular values (scaled for display); the right panel gives σ_1..σ_3 along the line.
    """
    arm, T_to, p0, home, _g = _inspection_arm()
    ys = np.linspace(-0.10, 0.26, 60)
    line = p0 + np.outer(ys, [0.0, 1.0, 0.0])
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (ys.size, 1))
    Q = _follow(arm, pose_matrix(line, quat), T_to, home, farthest=True)
    ok = ~np.isnan(Q).any(axis=1)
    ys, line, Q = ys[ok], line[ok], Q[ok]
    J = arm.object_jacobians(Q, T_to)
    radii_all = np.array([velocity_ellipsoid(Ji[:3])[1] for Ji in J])  # (n, 3)
    pick = np.linspace(0, ys.size - 1, points).round().astype(int)
    fig = plt.figure(figsize=(11.0, 4.8), dpi=120)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 28), np.linspace(0, np.pi, 14))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)  # (14, 28, 3)
    scale = 0.05  # [m] drawn per (m/s per rad/s)
    cmap = plt.get_cmap("viridis")
    for n_i, i in enumerate(pick):
        axes_i, radii = velocity_ellipsoid(J[i][:3])
        pts = line[i] + scale * (sphere * radii) @ axes_i.T
        ax.plot_surface(
            pts[..., 0], pts[..., 1], pts[..., 2], color=cmap(n_i / max(points - 1, 1)), alpha=0.55, lw=0
        )
    ax.plot(line[:, 0], line[:, 1], line[:, 2], "k--", lw=1.0)
    lo = line.min(axis=0) - 0.07
    hi = line.max(axis=0) + 0.07
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"translational velocity ellipsoids along the line (×{scale:g} m)")
    ax.set_xticks([-0.05, 0.0, 0.05])
    ax.set_box_aspect(tuple(hi - lo))
    ax.view_init(elev=22.0, azim=-60.0)
    ax2 = fig.add_subplot(1, 2, 2)
    for j in range(3):
        ax2.plot(ys, radii_all[:, j], lw=1.8, label=f"σ{j + 1}")
    ax2.plot(ys, np.prod(radii_all, axis=1), "k--", lw=1.2, label="w = σ1·σ2·σ3, Eq. (3)")
    for i in pick:
        ax2.axvline(ys[i], color="0.8", lw=0.8)
    ax2.set_xlabel("object y [m] (R1 stands at y = −0.6, stretching out)")
    ax2.set_ylabel("[m/s per rad/s]")
    ax2.set_title("singular values of the object Jacobian's linear rows")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def main() -> None:
    for make in (fig4_joint_limit_index, fig5_joint_limits_along_trajectory, fig6_manipulability_ellipsoid):
        print(make())


if __name__ == "__main__":
    main()
