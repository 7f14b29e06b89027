"""schemathesis, every check, against the real service with the operator token: no failure.

The long run is ``python -m scripts.openapi_conformance`` (100 examples per operation and phase); here a short
one with a fixed seed, bounded in time."""

from __future__ import annotations

import pytest

from scripts.openapi_conformance import run_schemathesis


@pytest.mark.timeout(400)
def test_schemathesis_finds_no_failure_against_the_openapi() -> None:
    status, report = run_schemathesis("inspection", max_examples=15, seed=7, max_time_s=300.0)
    assert status == 0, report
    # no failure; a warning may stand (GET /api/recordings/{name} answers 404 to the names schemathesis makes up,
    # as it should: there is no such recording)
    assert "Failures:" not in report, report
    assert " passed" in report, report
