"""§III-B..D, the service's form of each index: Eqs. (1)–(2) RJ, (3)–(8) Φ, (9)–(10) Av and CR (Eq. 11 is the
evaluator's product; the forms the tests compare these with are in ``tests/reference/``)."""

from robots.indices.collision_risk import availability_of, collision_risk_of, link_impact_times, transfer_times
from robots.indices.dexterity_index import (
    guard_core,
    horizon_weights,
    psi_reference,
    psi_reference_from_jacobians,
    step_directions,
)
from robots.indices.dexterity_kernel import dexterity_kernel
from robots.indices.distribution_sampling import DistributionSamples, sample_distribution
from robots.indices.gram_factors import GramFactors, scaled_gram_factors
from robots.indices.impact_time_scale import impact_time_scale
from robots.indices.index_errors import IndexInputError
from robots.indices.joint_limit_index import JointLimitInputError, weighted_joint_limit_index_batch
from robots.indices.manipulability import scaled_jacobian, velocity_ellipsoid

__all__ = [
    "DistributionSamples",
    "GramFactors",
    "IndexInputError",
    "JointLimitInputError",
    "availability_of",
    "collision_risk_of",
    "dexterity_kernel",
    "guard_core",
    "horizon_weights",
    "impact_time_scale",
    "link_impact_times",
    "psi_reference",
    "psi_reference_from_jacobians",
    "sample_distribution",
    "scaled_gram_factors",
    "scaled_jacobian",
    "step_directions",
    "transfer_times",
    "velocity_ellipsoid",
    "weighted_joint_limit_index_batch",
]
