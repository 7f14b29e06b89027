"""What one selection cycle takes and returns (§III–IV): the contract between the core and the service.

The service builds an :class:`EvaluationInput` every T_s from the backends' measured joints and the operator's
recent object trajectory; :class:`robots.selection.evaluator.Evaluator` returns a :class:`SelectionResult`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RobotInput:
    """One robot's state at the start of a cycle."""

    robot_id: str
    q: Array
    """Measured joints (6,) [rad]."""
    holding: bool
    """Its gripper holds the object (closed on it)."""
    grasp: int | None
    """Grasp (index into ``cube_grasps.grasp_table``: 0..5 the faces at 0°) it holds or is committed to; None
    when free."""
    faulted: bool = False
    """The backend is faulted or disconnected: the robot is never selected."""
    fault_reason: str | None = None


@dataclass(frozen=True)
class OperatorTrajectory:
    """The operator's recent object trajectory, oldest first, sampled at a constant rate (§III-A)."""

    times_s: Array
    """(n,) sample times [s]."""
    positions: Array
    """(n, 3) object positions in the world [m]."""
    orientations_wxyz: Array
    """(n, 4) object orientations, unit quaternions wxyz."""


@dataclass(frozen=True)
class EvaluationInput:
    time_s: float
    """Time of this cycle [s] (monotonic)."""
    robots: tuple[RobotInput, ...]
    trajectory: OperatorTrajectory
    active_id: str | None
    """The robot executing the task now (Rsel of the previous cycle), or None."""
    T_world_object: Array
    """(4, 4) the object's pose now (where the holding arm has it)."""
    busy_grasps: frozenset[int] = frozenset()
    """Grasps taken by a holding arm: their faces are not free for candidates at any jaw angle (the active one
    keeps its own)."""
    object_held: bool = False
    """The Virtual Robot holds the object still (a hold, or the active arm stopped by the guard): Eq. (9)
    then takes the active robot's t'_imp of a non-moving object (T_max, 0 at contact)."""


@dataclass(frozen=True)
class PredictedTrajectory:
    """§III-A: the current point (i = 0) and k predicted points, each a distribution Ω(p_i, d_i)."""

    times_s: Array
    """(k+1,) [s]: now, now + T_s, …, now + k·T_s."""
    positions: Array
    """(k+1, 3) [m]."""
    orientations_wxyz: Array
    """(k+1, 4)."""
    std: Array
    """(k+1, 6) per-dimension standard deviation d_i: 3 position [m], 3 orientation (rotation vector) [rad]."""
    acceleration: float
    """Predicted acceleration magnitude [m/s²] driving the A/B map of Eq. (12)."""
    window: int
    """Samples n used in the least-squares fit."""


@dataclass(frozen=True)
class ManipulabilityEllipsoid:
    """The translational velocity ellipsoid at the object frame (axes from the SVD, radii the singular values)."""

    center: Array
    """(3,) world position [m]."""
    axes: Array
    """(3, 3) columns: unit principal directions in the world."""
    radii: Array
    """(3,) singular values [m/s per unit joint speed]."""


@dataclass(frozen=True)
class RobotEvaluation:
    """One robot's indices in this cycle (for its best grasp)."""

    robot_id: str
    grasp: int | None
    """Best grasp (the current one for the active robot); None when no grasp is reachable."""
    q_grasp: Array | None
    """(6,) IK of the object now with that grasp [rad], None if unreachable."""
    RJ: float
    """Joint-limit index, Eq. (2) product over joints, [0, 1]."""
    J_bar: Array
    """(6,) per-joint weighted J_eval (Eq. 2)."""
    Phi: float
    """Predictive dexterity, Eqs. (3)–(8), normalised by ψ_ref, [0, 1]."""
    CR: float
    """Collision risk index, Eq. (10), [0, 1]."""
    t_imp_s: float
    """Predicted impact time t'_imp [s], capped at T_max."""
    t_transf_s: float
    """Transfer time to take the task over [s] (0 for the active robot)."""
    availability: float
    """Av, Eq. (9); < 0 discards the robot."""
    Reval: float
    """Eq. (11)."""
    dReval_dt: float
    """Least-squares slope of recent Reval [1/s]."""
    Q: float
    """Eq. (12), hysteresis included."""
    available: bool
    """Can be selected now (not faulted, Av ≥ 0, Reval > 0)."""
    reason: str | None
    """Why it cannot be selected (e.g. "unreachable", "joint limit J3", "singularity", "collision with pipe",
    "faulted: link lost", "cannot take over in time"); None when available."""
    ellipsoid: ManipulabilityEllipsoid | None = None
    min_distance_m: float = float("inf")
    """Smallest link distance now [m] and what it is to."""
    nearest_obstacle: str | None = None
    approach_path: Array | None = None
    """(m, 6) collision-free joint waypoints [rad] from its joints now to the pre-grasp of ``grasp``, planned
    when this robot is selected to take the task over (:mod:`robots.planning.approach_path`); None
    otherwise or when no path was found (the handover then tries the straight joint line)."""
    branch_ref: Array | None = None
    """(6,) joints [rad] on the IK branch the chain look-ahead (robots.selection.chain_lookahead) planned this
    grasp on: an approach to it takes the branch nearest these (its release windows depend on the branch); None:
    the branch nearest the arm's joints."""
    branch_ref_pose: Array | None = None
    """(4, 4) the object's predicted pose at which the planned approach meets it (``branch_ref`` is the grasp
    there): where the approach heads while the object's pose now is out of that branch's reach."""
    idle_path: Array | None = None
    """(m, 6) collision-free joint waypoints [rad] from its joints now to its idle posture, planned for an idle
    robot whose straight joint line there is blocked (:mod:`robots.planning.idle_path`); None otherwise."""
    time_to_trouble_s: float = float("inf")
    """Look-ahead (:mod:`robots.selection.time_to_trouble`): the active robot's time until it meets a joint
    limit, a singularity or the end of its reach along the extrapolated motion; another robot's time until its
    ``grasp``'s window closes [s]; inf when none within the horizon."""
    trouble: str | None = None
    """What it meets then ("joint limit J6", "singularity", "unreachable")."""


@dataclass(frozen=True)
class SelectionResult:
    time_s: float
    selected: str | None
    """Rsel, Eq. (13); None when no robot can continue safely."""
    hold_reason: str | None
    """Why the Virtual Robot must hold the object still (None when a robot can continue)."""
    prediction: PredictedTrajectory
    robots: dict[str, RobotEvaluation] = field(default_factory=dict)
    A: float = 1.0
    """The A of Eq. (12) used this cycle (B = 1 − A)."""
    compute_time_s: float = 0.0
    """Time the evaluation took [s]."""
    operator_speed_scale: float = 1.0
    """Fraction of the operator's speed the target may move at (1: not slowed): below 1 when no other robot
    can take over before the active one meets trouble at full speed (:mod:`robots.selection.time_to_trouble`)."""
    urgent: bool = False
    """The selection was forced by the urgency or look-ahead rule, over the hysteresis."""
