"""The kernels' disk cache is keyed on the core's sources: an edit anywhere in robots/ never runs stale code."""

from __future__ import annotations

import os
from pathlib import Path

import numba
import numpy as np
import pytest

import robots
from robots import compiled
from robots.compiled import warm_up


def test_the_source_hash_changes_with_any_file_of_the_package(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("X = 1\n")
    (tmp_path / "sub" / "b.py").write_text("def f():\n    return 2\n")
    first = compiled._source_hash(tmp_path)
    assert compiled._source_hash(tmp_path) == first
    (tmp_path / "sub" / "b.py").write_text("def f():\n    return 3\n")  # a called kernel edited
    second = compiled._source_hash(tmp_path)
    assert second != first
    (tmp_path / "a.py").write_text("X = 2\n")  # a module constant edited
    assert compiled._source_hash(tmp_path) not in (first, second)
    (tmp_path / "a.py").rename(tmp_path / "c.py")
    assert len({first, second, compiled._source_hash(tmp_path)}) == 3


@pytest.mark.skipif(bool(os.environ.get("NUMBA_CACHE_DIR")), reason="a user-set NUMBA_CACHE_DIR is used as it is")
def test_the_kernels_cache_is_the_directory_of_this_tree_s_hash() -> None:
    key = compiled._source_hash(Path(robots.__file__).resolve().parent)
    assert Path(numba.config.CACHE_DIR).name == f"kernels-{key}"


def _twice_py(x: float) -> float:
    return 2.0 * x


# a kernel like @kernel's but without the disk cache, so that each run compiles (a cache load is no compilation)
_twice = numba.njit(cache=False, error_model="numpy")(_twice_py)
compiled._KERNELS.append(_twice)


def test_a_kernel_compiling_after_the_warm_up_is_logged(caplog: pytest.LogCaptureFixture) -> None:
    warm_up()
    _twice(1.0)  # its first version: this test's kernel has no warm-up of its own
    caplog.clear()
    with caplog.at_level("WARNING", logger="robots.compiled"):
        assert _twice(np.ones(1))[0] == 2.0  # an array: another version, compiled now
        assert _twice(3.0) == 6.0  # a version it has: nothing to report
    late = [r.getMessage() for r in caplog.records]
    assert len(late) == 1
    assert "_twice" in late[0]
    assert "Array(float64" in late[0]
