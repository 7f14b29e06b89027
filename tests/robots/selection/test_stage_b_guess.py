"""The stage-B guess (last cycle's live grasps solved in the stage-A IK call) never changes a result.

The evaluator solves the sample poses of the candidates that reached the object last cycle together with
every candidate's stage-A poses; a wrong guess (a grasp no longer reachable, a newly reachable one) is
corrected by a second call. Whatever the guess, every cycle's SelectionResult must be the one an evaluator
without a guess computes.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from robots.selection.selection_result import SelectionResult

sys.path.insert(0, str(Path(__file__).parent))
from evaluator_helpers import holder_input, line_trajectory, make_evaluator


def _fields(x: object, prefix: str = "") -> dict[str, object]:
    """Every leaf of a (nested) result, by path; compute_time_s left out."""
    out: dict[str, object] = {}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        for f in dataclasses.fields(x):
            if f.name != "compute_time_s":
                out.update(_fields(getattr(x, f.name), f"{prefix}.{f.name}"))
    elif isinstance(x, dict):
        for k in sorted(x):
            out.update(_fields(x[k], f"{prefix}[{k}]"))
    else:
        out[prefix] = x
    return out


def _assert_same(a: SelectionResult, b: SelectionResult) -> None:
    fa, fb = _fields(a), _fields(b)
    assert fa.keys() == fb.keys()
    for key, va in fa.items():
        vb = fb[key]
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            np.testing.assert_array_equal(np.asarray(va), np.asarray(vb), err_msg=key)
        else:
            assert va == vb or (va != va and vb != vb), key  # NaN == NaN


@pytest.mark.parametrize("guess", ["none", "all", "alternate"])
def test_any_guess_gives_the_same_results(guess: str) -> None:
    plain, guessed = make_evaluator("inspection"), make_evaluator("inspection")
    p0 = np.array(plain.cell.object.initial_pose.position)
    for cycle in range(8):
        # the object sweeps 8 cm in y: grasps become reachable and unreachable along the way
        p_end = p0 + np.array([0.0, 0.01 * cycle, 0.0])
        traj = line_trajectory(p_end, [0.0, 0.07, 0.0], t_end=1.0 + 0.144 * cycle)
        inp = holder_input(plain, traj)
        inp_free = dataclasses.replace(
            inp,
            robots=tuple(dataclasses.replace(r, holding=False, grasp=None) for r in inp.robots),
            active_id=None,
            busy_grasps=frozenset(),
        )
        for case in (inp, inp_free):
            plain._ik.live_last.clear()  # never a guess: every live candidate in the second call
            if guess == "none":
                guessed._ik.live_last.clear()
            elif guess == "all":
                guessed._ik.live_last.update({rid: frozenset(range(6)) for rid in guessed.arms})
            else:  # a wrong half of the grasps, changing every cycle
                guessed._ik.live_last.update({rid: frozenset(range(cycle % 2, 6, 2)) for rid in guessed.arms})
            _assert_same(plain.evaluate(case), guessed.evaluate(case))
