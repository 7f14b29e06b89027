"""The cell configuration: robots, gripper, object, obstacles, camera, selection parameters, server.

Pure data (pydantic), read from YAML by :mod:`config.loader`. Every length is in metres, every angle in
radians unless a field name says otherwise (``*_deg``), every time in seconds. Poses are given as a position
``[x, y, z]`` (m) and a unit quaternion ``wxyz`` in the world frame (or the frame the field names).

Symbols follow ``shared/paper/EQUATIONS.md`` (T_s, T_c, k, N, M, b, L, σ_threshold, T_max, hysteresis k,
A/B map, t_transf).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic.json_schema import JsonDict

Number = Annotated[float, Field(strict=True)]
"""A JSON/YAML number (an integer is one too); a boolean or a string is refused, never read as 0, 1 or a float."""
Vec3 = tuple[Number, Number, Number]
QuatWxyz = tuple[Number, Number, Number, Number]

QUATERNION_MIN_COMPONENT = 1e-9
"""A quaternion needs one component at least this large in magnitude (else it is "zero": no direction)."""
NON_ZERO_QUATERNION_SCHEMA: JsonDict = {
    "contains": {"anyOf": [{"minimum": QUATERNION_MIN_COMPONENT}, {"maximum": -QUATERNION_MIN_COMPONENT}]}
}
"""The same rule in the JSON Schema, so a schema-valid orientation is always accepted (schemathesis checks)."""

PACKAGE_DIR = Path(__file__).resolve().parent
"""Folder of this package: relative URDF paths are resolved against the repository root above it."""
REPO_DIR = PACKAGE_DIR.parent


class StrictModel(BaseModel):
    """Base of every config model: unknown fields are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=True)


class Pose(StrictModel):
    """A rigid pose: position [m] and orientation as a unit quaternion (w, x, y, z)."""

    position: Vec3 = (0.0, 0.0, 0.0)
    """Position [m]."""
    orientation: QuatWxyz = Field((1.0, 0.0, 0.0, 0.0), json_schema_extra=NON_ZERO_QUATERNION_SCHEMA)
    """Orientation, unit quaternion in (w, x, y, z) order; normalised on load."""

    @field_validator("position")
    @classmethod
    def _finite_position(cls, v: Vec3) -> Vec3:
        if not all(math.isfinite(c) for c in v):
            raise ValueError("position must be finite")
        return v

    @field_validator("orientation")
    @classmethod
    def _unit_quaternion(cls, v: QuatWxyz) -> QuatWxyz:
        if not all(math.isfinite(c) for c in v):
            raise ValueError("orientation must be finite")
        if max(abs(c) for c in v) < QUATERNION_MIN_COMPONENT:
            raise ValueError("orientation must be a non-zero quaternion (w, x, y, z)")
        m = max(abs(c) for c in v)
        if m > 1e150:  # scaled first: components near 1e308 must not overflow the norm to inf (then zero)
            v = (v[0] / m, v[1] / m, v[2] / m, v[3] / m)
        n = math.sqrt(sum(c * c for c in v))  # as before for every ordinary quaternion: the same bits
        w, x, y, z = (c / n for c in v)
        return (w, x, y, z)


# ----------------------------------------------------------------------------------------------------------
# Robots and their backends


class SimBackendConfig(StrictModel):
    """The simulated RX60: tracks commanded joints under the joint speed limits."""

    kind: Literal["sim"] = "sim"
    feedback_period_s: float = Field(0.018, gt=0.0)
    """Period of measured-joint reports [s] (T_c)."""
    tracking_lag_s: float = Field(0.0, ge=0.0)
    """Extra first-order lag of the simulated servo [s]; 0 reaches each command within speed limits."""


class Val3BackendConfig(StrictModel):
    """A CS8 controller running ros-industrial/staubli_val3_driver (simple_message over TCP)."""

    kind: Literal["val3"] = "val3"
    host: str = "127.0.0.1"
    motion_port: int = Field(11000, ge=1, le=65535)
    state_port: int = Field(11002, ge=1, le=65535)
    connect_timeout_s: float = Field(2.0, gt=0.0)
    reply_timeout_s: float = Field(0.5, gt=0.0)
    """A JOINT_TRAJ_PT service request without a reply within this time faults the arm [s]."""
    feedback_timeout_s: float = Field(0.1, gt=0.0)
    """No JOINT_POSITION for this long faults the arm [s] (the driver sends one every 20 ms)."""
    reconnect_backoff_s: tuple[float, float] = (0.2, 5.0)
    """First and largest delay between reconnection attempts [s] (doubling)."""


BackendConfig = Annotated[SimBackendConfig | Val3BackendConfig, Field(discriminator="kind")]


class RobotConfig(StrictModel):
    """One arm of the cell."""

    id: str = Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_\-]+$")
    """Robot id used in messages and URLs (e.g. "R1")."""
    urdf: str = "robots/description/rx60.urdf"
    """URDF path, relative to the repository root or absolute."""
    base: Pose = Pose()
    """Pose of the URDF's base link in the world frame."""
    home_q: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    """Joint configuration at start-up [rad] (URDF zero), before the idle posture takes over."""
    joint_lower: tuple[float, float, float, float, float, float] | None = None
    """Position limits [rad]; ``None`` takes the URDF's (which are the paper's ∩ the manual's)."""
    joint_upper: tuple[float, float, float, float, float, float] | None = None
    speed_scale: float = Field(1.0, gt=0.0, le=1.0)
    """Fraction of the URDF's (nominal) joint speeds the service may command."""
    backend: BackendConfig = SimBackendConfig()

    def urdf_path(self) -> Path:
        p = Path(self.urdf)
        return p if p.is_absolute() else REPO_DIR / p


class GripperConfig(StrictModel):
    """A pneumatic parallel gripper mounted on the flange (tool z along flange z)."""

    length: float = Field(0.14, gt=0.0, le=0.5)
    """Flange to the tool centre point (between the jaw tips) [m]."""
    body_radius: float = Field(0.035, gt=0.0)
    """Radius of the gripper body's collision capsule [m]."""
    body_length: float = Field(0.07, gt=0.0)
    """Length of the gripper body from the flange [m]; fingers cover the rest up to ``length``."""
    finger_thickness: float = Field(0.012, gt=0.0)
    """Finger collision capsule diameter [m]."""
    jaw_opening: float = Field(0.09, gt=0.0)
    """Distance between the jaws when open [m]; must exceed the cube size."""
    close_time_s: float = Field(0.25, gt=0.0)
    open_time_s: float = Field(0.2, gt=0.0)


class ObjectConfig(StrictModel):
    """The manipulated object: a cube with one grasp point per face, each face at one or more jaw angles."""

    size: float = Field(0.06, gt=0.0, le=0.3)
    """Edge length of the cube [m]."""
    initial_pose: Pose = Pose()
    """The object's pose in the world at start-up."""
    initial_holder: str | None = None
    """Robot holding the object at start-up (default: the first robot)."""
    initial_grasp: int | None = Field(None, ge=0)
    """Grasp at start-up (0..5: faces +x, −x, +y, −y, +z, −z of the object at 0°, then the further jaw angles:
    ``cube_grasps.grasp_table``); default: the best."""
    pregrasp_standoff: float = Field(0.08, gt=0.0)
    """Pre-grasp distance along the face normal [m]."""
    grasp_depth: float = Field(0.021, gt=0.0)
    """How far the jaw tips reach over a face [m] (≤ size/2): the TCP is this far inside the face."""

    jaw_angles_deg: tuple[float, ...] = Field((0.0,), min_length=1, max_length=4)
    """Faces are offered at these jaw angles about their normal [deg], the first 0 (the paper's grasp): every
    face at 0°, the faces of ``jaw_angle_faces`` also at the others (``robots/kinematics/cube_grasps.py``,
    README "Grasps"). Each grasp costs selection-cycle time."""
    jaw_angle_faces: tuple[Literal["+x", "-x", "+y", "-y", "+z", "-z"], ...] | None = None
    """The faces offered at the further jaw angles (None: all six)."""

    @model_validator(mode="after")
    def _depth_within_cube(self) -> ObjectConfig:
        if self.grasp_depth > 0.5 * self.size:
            raise ValueError("grasp_depth must not exceed half the cube size")
        a = self.jaw_angles_deg
        if a[0] != 0.0:
            raise ValueError("jaw_angles_deg must start with 0 (grasps 0..5 are the paper's)")
        if not all(math.isfinite(x) and -360.0 < x < 360.0 for x in a):
            raise ValueError("jaw_angles_deg must be finite, within (−360, 360)")
        if len({round(x % 360.0, 6) for x in a}) != len(a):
            raise ValueError("jaw_angles_deg must be distinct modulo 360°")
        faces = self.jaw_angle_faces
        if faces is not None and (not faces or len(set(faces)) != len(faces)):
            raise ValueError("jaw_angle_faces must name distinct faces (or be left out for all six)")
        n = 6 + (len(a) - 1) * (6 if faces is None else len(faces))
        if self.initial_grasp is not None and self.initial_grasp >= n:
            raise ValueError(f"initial_grasp must be below {n} (the cell's grasps)")
        return self


class BoxObstacle(StrictModel):
    kind: Literal["box"] = "box"
    name: str
    pose: Pose = Pose()
    size: Vec3 = Field(description="full extents along x, y, z [m]")


class CylinderObstacle(StrictModel):
    kind: Literal["cylinder"] = "cylinder"
    name: str
    pose: Pose = Pose()
    radius: float = Field(gt=0.0)
    length: float = Field(gt=0.0, description="along the local z axis, centred on the pose [m]")


class CapsuleObstacle(StrictModel):
    kind: Literal["capsule"] = "capsule"
    name: str
    pose: Pose = Pose()
    radius: float = Field(gt=0.0)
    length: float = Field(gt=0.0, description="of the cylindrical part, along local z [m]")


class SphereObstacle(StrictModel):
    kind: Literal["sphere"] = "sphere"
    name: str
    pose: Pose = Pose()
    radius: float = Field(gt=0.0)


class MeshObstacle(StrictModel):
    kind: Literal["mesh"] = "mesh"
    name: str
    pose: Pose = Pose()
    path: str = Field(description="STL/OBJ/DAE file, relative to the repository root or absolute")
    scale: Vec3 = (1.0, 1.0, 1.0)


Obstacle = Annotated[
    BoxObstacle | CylinderObstacle | CapsuleObstacle | SphereObstacle | MeshObstacle,
    Field(discriminator="kind"),
]


class CameraConfig(StrictModel):
    """An inspection camera. Its line of sight to the object is a volume no link may enter (§III-D)."""

    name: str = "camera"
    pose: Pose
    """Camera pose in the world; the optical axis is the local +z (OpenCV convention)."""
    fov_deg: float = Field(40.0, gt=0.0, lt=179.0)
    """Full field of view [deg]."""
    line_of_sight_radius: float = Field(0.05, gt=0.0)
    """Radius of the capsule from the camera to the object that must stay free [m]."""
    line_of_sight_clearance: float = Field(0.06, ge=0.0)
    """The volume stops this far short of the object's centre, so the holding jaws do not count [m]."""


# ----------------------------------------------------------------------------------------------------------
# The method's parameters (EQUATIONS.md)


class PredictionConfig(StrictModel):
    """§III-A: polynomial position prediction, SLERP orientation extrapolation, learnt deviations."""

    horizon_steps: int = Field(5, ge=1, le=20)
    """k: predicted points, one per selection period."""
    window_min: int = Field(4, ge=3)
    """n_min: fewest operator samples in the least-squares fit."""
    window_max: int = Field(20, ge=3)
    """n_max: most operator samples in the fit."""
    window_gain: float = Field(2.0, gt=0.0)
    """c_n in n = clamp(round(c_n / (mean‖a‖ + ε)), n_min, n_max) [m/s²]."""
    prior_position_std: float = Field(0.01, gt=0.0)
    """Prior per-step position deviation until enough prediction errors are observed [m]."""
    prior_orientation_std: float = Field(0.05, gt=0.0)
    """Prior per-step orientation deviation [rad]."""
    prior_joint_std: float = Field(0.02, gt=0.0)
    """Prior per-step joint deviation d' [rad]."""
    min_error_samples: int = Field(5, ge=1)
    """Observed errors needed at a horizon step before they replace the prior."""
    deviation_floor_fraction: float = Field(0.5, ge=0.0, le=1.0)
    """The learnt d_i and d'_i (i ≥ 1) never fall below this fraction of their prior: a still operator
    would otherwise shrink them to 0 and Φ with them (robots/prediction/prediction_deviation.py). 0: the
    unfloored running RMS of EQUATIONS.md §A."""

    @model_validator(mode="after")
    def _window_order(self) -> PredictionConfig:
        if self.window_min > self.window_max:
            raise ValueError("window_min must not exceed window_max")
        return self


class JointLimitConfig(StrictModel):
    """§III-B, Eqs. (1)–(2)."""

    b: float = Field(4.0, ge=1.0)
    """Shape parameter of J_eval (Eq. 1): larger b penalises only near the limits."""


class DexterityConfig(StrictModel):
    """§III-C, Eqs. (3)–(8)."""

    samples_next: int = Field(16, ge=1, le=512)
    """N: samples of the next point's distribution (Eqs. 5–6)."""
    samples_current: int = Field(16, ge=1, le=512)
    """M: samples of a predicted point's own distribution (Eqs. 7–8)."""
    coverage_sigmas: float = Field(2.0, gt=0.0)
    """c: samples cover ±c·d of each distribution."""
    characteristic_length: float = Field(0.3, gt=0.0)
    """L: rotation rows of the object Jacobian are scaled by L [m] so that rotation and translation mix."""
    translation_only: bool = False
    """Use the 3-D (translation) ellipsoid only, as drawn in the paper's Fig. 7."""
    sigma_threshold: float = Field(0.02, ge=0.0)
    """σ_threshold: any sample with σ_min below it makes Φ = 0 (singularity guard) [m/s per rad/s]."""
    horizon_weights: Literal["inverse_step", "deviation", "inverse_deviation"] = "inverse_step"
    """ω_i ∝ 1/(i+1) (default), ∝ the deviation of Ω(p_{i+1}) (``deviation``: the paper's literal reading) or
    ∝ 1/deviation (``inverse_deviation``; before issue 11 it was mislabelled as the paper's reading)."""
    singularity_guard: Literal["core", "every_sample"] = "core"
    """Which samples the singularity guard (Eqs. 5–8) looks at: those in the 68 % core of each predicted
    distribution (default) or every sample of the ±c·d box (the paper's literal reading)."""
    psi_ref_percentile: float = Field(95.0, gt=0.0, le=100.0)
    """ψ_ref: this percentile of σ_max over random reachable configurations of the arm model. Φ = ψ/ψ_ref
    along the predicted motions then lives in about [0, 0.3], not [0, 1] (README, benchmarks/bench_phi_range)."""


class CollisionConfig(StrictModel):
    """§III-D, Eqs. (9)–(10)."""

    t_max_s: float = Field(5.0, gt=0.0)
    """T_max: impact time used when nothing approaches [s]."""
    safety_distance: float = Field(0.02, ge=0.0)
    """Distances are measured minus this margin; the guard refuses commands inside it [m]."""
    handover_safety_distance: float = Field(0.005, ge=0.0)
    """Smaller margin between the two grippers on the shared cube during a transfer [m]."""
    t_transf_s: float | None = Field(None, gt=0.0)
    """Fixed transfer time as in the paper [s]; ``None`` estimates it from the approach motion."""
    t_transf_overhead_s: float = Field(0.3, ge=0.0)
    """Added to the estimated approach time (settling, confirmation) [s]."""
    cr_scale: Literal["horizon", "best_available"] = "horizon"
    """Eq. (10)'s denominator: T_max (default) or the paper's max_j t'_imp over the robots that could take the
    task (robots/indices/impact_time_scale.py says why the default departs from it)."""


class SelectionConfig(StrictModel):
    """§IV, Eqs. (12)–(13)."""

    hysteresis_k: float = Field(1.3, ge=1.0)
    """k > 1 multiplies the Q of the robot executing the task."""
    accel_low: float = Field(0.2, ge=0.0)
    """Predicted acceleration magnitude at or below which A = a_max [m/s²]."""
    accel_high: float = Field(2.0, gt=0.0)
    """Predicted acceleration magnitude at or above which A = a_min [m/s²]."""
    a_max: float = Field(0.9, ge=0.0, le=1.0)
    a_min: float = Field(0.5, ge=0.0, le=1.0)
    slope_cycles: int = Field(5, ge=2, le=50)
    """Evaluations used in the least-squares slope dReval/dt."""
    urgency_availability: float | None = Field(0.3, gt=0.0, le=1.0)
    """Urgency rule (beyond the paper): when the best other available robot has 0 ≤ Av < this, select it
    regardless of the hysteresis; None: off."""
    auto_hysteresis: bool = False
    """Tune k online from the observed transfer rate (beyond the paper); off keeps the paper's fixed k."""
    lookahead_horizon_s: float = Field(4.0, ge=0.0)
    """Look-ahead (beyond the paper, robots.selection.time_to_trouble): how far the operator's motion is
    extrapolated to find the active arm's time to trouble and each candidate grasp's window [s]; 0: off."""
    chain_horizon_s: float = Field(20.0, ge=0.0)
    """Chain look-ahead (beyond the paper, robots.selection.chain_lookahead): how far the operator's motion is
    extrapolated to plan the handover chain with the feasibility oracle's tests [s]; 0: off (the time-to-trouble
    rule alone decides)."""
    chain_fine_horizon_s: float = Field(8.0, ge=0.0)
    """The chain look-ahead evaluates every pose up to this far [s], every second one beyond (the far part only
    ranks the options: is there a successor after the next hold?)."""
    lookahead_step_s: float = Field(0.25, gt=0.0)
    """Spacing of the look-ahead's poses [s]."""
    lookahead_margin_s: float = Field(0.5, ge=0.0)
    """A handover starts when the active arm's time to trouble is below a candidate's t_transf plus this [s]."""
    min_operator_speed_scale: float = Field(0.2, gt=0.0, le=1.0)
    """The operator is never slowed below this fraction of the speed asked for (then the arms hold)."""

    @model_validator(mode="after")
    def _ab_map(self) -> SelectionConfig:
        if self.accel_low >= self.accel_high:
            raise ValueError("accel_low must be below accel_high")
        if self.a_min > self.a_max:
            raise ValueError("a_min must not exceed a_max")
        return self


class TimingConfig(StrictModel):
    """§V: selection and communication periods."""

    selection_period_s: float = Field(0.144, gt=0.0)
    """T_s [s]."""
    comm_period_s: float = Field(0.018, gt=0.0)
    """T_c [s]."""
    twist_timeout_s: float = Field(0.2, gt=0.0)
    """A twist command expires after this long without a new one (deadman) [s]."""

    @model_validator(mode="after")
    def _periods(self) -> TimingConfig:
        if self.comm_period_s > self.selection_period_s:
            raise ValueError("comm_period_s must not exceed selection_period_s")
        return self


class PlanningConfig(StrictModel):
    """§G (beyond the paper): handover and idle-arm parameters."""

    approach_speed: float = Field(0.5, gt=0.0)
    """Straight approach/retreat speed along the face normal [m/s] (the RX60's Cartesian maximum is 1.8 m/s;
    every step is still within the joint speed limits and guard-checked)."""
    contact_speed: float = Field(0.1, gt=0.0)
    """Approach speed over the last ``contact_distance`` before the jaws reach their grasp [m/s]."""
    contact_distance: float = Field(0.01, ge=0.0)
    """The slow end of the approach leg [m]."""
    both_hold_s: float | None = Field(None, ge=0.0)
    """Both grippers hold the object together at least this long before the outgoing one opens [s]; None:
    two communication periods (one command with both holding, one feedback confirming it)."""
    retreat_clearance: float | None = Field(None, gt=0.0)
    """The retreat along the face normal ends the transfer this far from the grasp [m] (the open jaws are
    off the face; the arm then leaves as an idle arm); None: ``object.grasp_depth`` + 10 mm, at most the
    pre-grasp standoff."""
    grasp_timeout_s: float = Field(2.0, gt=0.0)
    """The incoming gripper must report CLOSED within this, else the transfer aborts [s]."""
    stall_timeout_s: float = Field(2.0, gt=0.0)
    """An approach without progress this long aborts [s]."""
    idle_backoff_factors: tuple[float, ...] = (2.0, 1.5, 2.5, 3.0, 1.0)
    """Idle arm: back-off candidates in multiples of pregrasp_standoff, preferred first."""
    idle_wanted_clearance: float = Field(0.10, ge=0.0)
    """Clearance [m] beyond which an idle candidate counts as clear (the earliest such factor is taken)."""


class MethodConfig(StrictModel):
    """Every parameter of the paper's method."""

    prediction: PredictionConfig = PredictionConfig()
    joint_limits: JointLimitConfig = JointLimitConfig()
    dexterity: DexterityConfig = DexterityConfig()
    collision: CollisionConfig = CollisionConfig()
    selection: SelectionConfig = SelectionConfig()
    timing: TimingConfig = TimingConfig()
    planning: PlanningConfig = PlanningConfig()


class ServerConfig(StrictModel):
    """Where the service listens. Loopback by default: nothing reaches it from the network."""

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)
    viewer_port: int = Field(8080, ge=1, le=65535)
    token: str | None = None
    """Operator token; ``VROBOT_TOKEN`` overrides it; when both are unset one is generated at start-up."""
    max_step_m: float = Field(0.05, gt=0.0)
    """A pose command farther than this from the client's previous pose (and from the current target) is a
    jump and is refused [m]."""
    max_step_rad: float = Field(0.5, gt=0.0)
    """A pose command rotated more than this from the client's previous pose (and from the current target) is
    a jump and is refused [rad]."""
    max_linear_speed: float = Field(0.25, gt=0.0)
    """Twist commands are refused above this linear speed; the target moves toward a pose command at most this
    fast [m/s]."""
    max_angular_speed: float = Field(1.0, gt=0.0)
    """Twist commands are refused above this angular speed; the target turns toward a pose command at most
    this fast [rad/s]."""
    max_lead_m: float = Field(0.05, gt=0.0)
    """The operator's target never runs farther than this ahead of the object: it waits for the arms [m]."""
    max_lead_rad: float = Field(0.5, gt=0.0)
    """... nor rotated more than this from it [rad]."""


class CellConfig(StrictModel):
    """A whole cell: what the service loads at start-up."""

    name: str
    description: str = ""
    robots: list[RobotConfig] = Field(min_length=1)
    gripper: GripperConfig = GripperConfig()
    object: ObjectConfig = ObjectConfig()
    obstacles: list[Obstacle] = []
    camera: CameraConfig | None = None
    method: MethodConfig = MethodConfig()
    server: ServerConfig = ServerConfig()

    @model_validator(mode="after")
    def _consistent(self) -> CellConfig:
        ids = [r.id for r in self.robots]
        if len(set(ids)) != len(ids):
            raise ValueError(f"robot ids must be unique, got {ids}")
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            raise ValueError(f"obstacle names must be unique, got {names}")
        if self.object.initial_holder is not None and self.object.initial_holder not in ids:
            raise ValueError(f"object.initial_holder {self.object.initial_holder!r} is not a robot id {ids}")
        if self.gripper.jaw_opening <= self.object.size:
            raise ValueError("gripper.jaw_opening must exceed object.size")
        return self

    def robot(self, robot_id: str) -> RobotConfig:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise KeyError(robot_id)
