"""The singularity guard's core: the samples in the 68.3 % region of Ω(p, d) (robots.indices.dexterity_index)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.indices.dexterity_index import GUARD_PROBABILITY, guard_core
from robots.indices.index_errors import IndexInputError
from tests.reference.dexterity_index_reference import dexterity_index_stacked


@pytest.mark.parametrize("dims", [1, 2, 3, 4, 5, 6])
def test_the_core_holds_68_percent_of_a_gaussian_in_any_dimension(dims: int) -> None:
    rng = np.random.default_rng(dims)
    std = np.zeros(6)
    std[:dims] = rng.uniform(0.001, 0.1, dims)
    offsets = rng.standard_normal((200_000, 6)) * std
    share = float(np.mean(guard_core(offsets, std)))
    assert share == pytest.approx(GUARD_PROBABILITY, abs=0.004)


def test_one_dimension_is_the_plus_minus_one_sigma_interval() -> None:
    std = np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0])
    offsets = np.zeros((4, 6))
    offsets[:, 1] = [0.0, 0.0199, 0.0201, -0.03]
    assert guard_core(offsets, std).tolist() == [True, True, False, False]


def test_a_distribution_without_deviation_has_every_sample_in_its_core() -> None:
    assert guard_core(np.zeros((3, 6)), np.zeros(6)).all()


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-5.0, 5.0), min_size=6, max_size=6),
    st.lists(st.floats(1e-3, 1.0), min_size=6, max_size=6),
    st.floats(0.01, 100.0),
)
def test_the_core_does_not_depend_on_units(z: list[float], d: list[float], scale: float) -> None:
    """Offsets and deviations scaled together (m → mm, rad → mrad) keep the same samples in the core."""
    std = np.asarray(d)
    offsets = (np.asarray(z) * std)[None]
    assert guard_core(offsets, std)[0] == guard_core(offsets * scale, std * scale)[0]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(1e-3, 1.0), min_size=6, max_size=6), st.floats(0.0, 1.0))
def test_a_sample_closer_to_the_mean_than_a_core_sample_is_in_the_core(d: list[float], shrink: float) -> None:
    std = np.asarray(d)
    on_edge = np.full((1, 6), 2.65 / np.sqrt(6.0)) * std  # radius √χ²_6(0.683) ≈ 2.653 · (1 − tiny)
    assert guard_core(on_edge * 0.999, std)[0]
    assert guard_core(on_edge * 0.999 * shrink, std)[0]
    assert not guard_core(on_edge * 1.01, std)[0]


def test_bad_input_is_refused() -> None:
    with pytest.raises(IndexInputError):
        guard_core(np.zeros((2, 5)), np.zeros(5))
    with pytest.raises(IndexInputError):
        guard_core(np.zeros((2, 6)), -np.ones(6))
    with pytest.raises(IndexInputError):
        guard_core(np.full((2, 6), np.nan), np.ones(6))


def _one_step(target_sigma_min: list[float]) -> dict[str, np.ndarray]:
    """One candidate, one step from the current pose to N = len(...) targets, a well-conditioned source."""
    n = len(target_sigma_min)
    m = 6
    U = np.broadcast_to(np.eye(m), (1, 1, 1, m, m)).copy()
    sigma = np.full((1, 1, 1, m), 0.3)
    u = np.zeros((1, 1, n, m))
    u[..., 0] = 1.0
    return {
        "src_U": U,
        "src_sigma": sigma,
        "src_valid": np.ones((1, 1, 1), dtype=bool),
        "src_densities": np.ones((1, 1)),
        "u": u,
        "moving": np.ones((1, 1, n), dtype=bool),
        "next_valid": np.ones((1, 1, n), dtype=bool),
        "next_sigma_min": np.asarray(target_sigma_min, dtype=np.float64)[None, None],
        "next_densities": np.ones((1, n)),
        "next_std": np.full((1, 6), 0.01),
    }


def test_a_singular_sample_outside_the_core_does_not_zero_phi_but_inside_it_does() -> None:
    args = _one_step([0.05, 0.05, 0.001])  # the third target sample is singular
    common = {"L": 0.3, "psi_ref": 0.3, "sigma_threshold": 0.02}
    every = dexterity_index_stacked(**args, **common)
    outside = dexterity_index_stacked(**args, **common, next_guard=np.array([[True, True, False]]))
    inside = dexterity_index_stacked(**args, **common, next_guard=np.array([[True, False, True]]))
    assert every.singular[0]
    assert every.Phi[0] == 0.0
    assert not outside.singular[0]
    assert outside.Phi[0] > 0.0
    assert inside.singular[0]
    assert inside.Phi[0] == 0.0
    # σ_min reported is still the smallest of every sample seen
    assert outside.sigma_min[0] == pytest.approx(0.001)
