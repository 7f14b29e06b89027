"""Eq. (11): Reval = RJ·Φ·CR with the first zero factor named."""

from __future__ import annotations

import pytest

from robots.indices.index_errors import IndexInputError
from tests.reference.evaluation_index_reference import evaluation_index


def test_product_and_reason() -> None:
    r = evaluation_index(0.5, 0.8, 0.9)
    assert r.Reval == pytest.approx(0.36)
    assert r.zero_factor is None
    assert evaluation_index(0.0, 0.8, 0.0).zero_factor == "joint limits"
    assert evaluation_index(0.4, 0.0, 1.0) == evaluation_index(0.4, 0.0, 1.0)
    assert evaluation_index(0.4, 0.0, 1.0).zero_factor == "dexterity"
    assert evaluation_index(0.4, 0.3, 0.0).zero_factor == "collision risk"


def test_out_of_range_is_refused() -> None:
    with pytest.raises(IndexInputError):
        evaluation_index(1.2, 0.5, 0.5)
    with pytest.raises(IndexInputError):
        evaluation_index(0.5, float("nan"), 0.5)
