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

from robots.indices.joint_limit_index import joint_distance, joint_limit_evaluation  # noqa: E402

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


def main() -> None:
    for make in (fig4_joint_limit_index,):
        print(make())


if __name__ == "__main__":
    main()
