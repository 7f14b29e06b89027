"""Record the full SelectionResult of benchmark cycles, then check a changed evaluator still returns them.

For performance work on the selection cycle (issue #3: "without changing a single result"): record with the
code before the change, check after every step. Seven variants of the benchmark's moving operator
(``benchmarks.bench_selection_cycle.CycleRig``): the two main cases (holding, every grasp free) for 50 cycles,
and M ≠ N, four robots, the ``every_sample`` guard and the translation-only dexterity for 15 cycles each.
Every field of every result is compared (``compute_time_s`` aside): floats to a relative 1e-12, everything
else (names, reasons, the selected robot, bools, shapes) exactly.

    python -m scripts.selection_golden record /tmp/golden.pkl    # before
    python -m scripts.selection_golden check /tmp/golden.pkl     # after each change
    python -m scripts.selection_golden check /tmp/golden.pkl --summary   # which fields differ, per variant
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from benchmarks.bench_selection_cycle import CycleRig, _extra_robots
from config.loader import load_cell

REL_TOL = 1e-12
"""Relative tolerance on floats (absolute below 1)."""


def _flatten(x: object, prefix: str, out: dict[str, object]) -> None:
    """Every leaf of a (nested) result by its path."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        for f in dataclasses.fields(x):
            if f.name != "compute_time_s":
                _flatten(getattr(x, f.name), f"{prefix}.{f.name}", out)
    elif isinstance(x, dict):
        for k in sorted(x):
            _flatten(x[k], f"{prefix}[{k}]", out)
    elif isinstance(x, tuple | list):
        for i, v in enumerate(x):
            _flatten(v, f"{prefix}[{i}]", out)
    elif isinstance(x, np.ndarray):
        out[prefix] = x.copy()
    else:
        out[prefix] = x


def _rigs() -> Iterator[tuple[str, CycleRig, int]]:
    """(name, rig, cycles) of every variant."""
    yield "holding", CycleRig(load_cell("inspection"), holding=True), 50
    yield "all grasps", CycleRig(load_cell("inspection"), holding=False), 50
    for name, holding in (("M=8 holding", True), ("M=8 all grasps", False)):
        c = load_cell("inspection")
        c.method.dexterity.samples_current = 8
        yield name, CycleRig(c, holding=holding), 15
    yield "4 robots", CycleRig(_extra_robots(load_cell("inspection"), 4), holding=False), 15
    c = load_cell("inspection")
    c.method.dexterity.singularity_guard = "every_sample"
    yield "every_sample guard", CycleRig(c, holding=True), 15
    c = load_cell("inspection")
    c.method.dexterity.translation_only = True
    yield "translation only", CycleRig(c, holding=True), 15


def run() -> dict[tuple[str, int], dict[str, object]]:
    """The flattened result of every cycle of every variant."""
    results: dict[tuple[str, int], dict[str, object]] = {}
    for name, rig, cycles in _rigs():
        for c in range(cycles):
            out: dict[str, object] = {}
            _flatten(rig.ev.evaluate(rig.input(c)), "", out)
            results[(name, c)] = out
    return results


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        x, y = np.asarray(a), np.asarray(b)
        if x.shape != y.shape or x.dtype != y.dtype:
            return False
        if x.dtype.kind != "f":
            return bool(np.array_equal(x, y))
        finite = np.isfinite(x) & np.isfinite(y)
        if not np.array_equal(x[~finite], y[~finite], equal_nan=True):
            return False
        return bool(np.all(np.abs(x[finite] - y[finite]) <= REL_TOL * np.maximum(1.0, np.abs(y[finite]))))
    if isinstance(a, float) and isinstance(b, float):
        if not (np.isfinite(a) and np.isfinite(b)):
            return a == b or (a != a and b != b)
        return abs(a - b) <= REL_TOL * max(1.0, abs(b))
    return type(a) is type(b) and a == b


def check(path: Path, *, summary: bool = False) -> int:
    """Number of fields that differ from the recording at ``path`` (printed, the first 20).

    ``summary``: also, per variant, how many cycles differ and in which fields (a field path without its
    cycle), to explain an intended change field by field."""
    with path.open("rb") as f:
        reference: dict[tuple[str, int], dict[str, object]] = pickle.load(f)
    now = run()
    bad = 0
    by_field: dict[tuple[str, str], set[int]] = {}
    for key, fields in reference.items():
        got = now.get(key, {})
        for name in sorted(fields.keys() | got.keys()):
            if name not in fields or name not in got or not _same(got[name], fields[name]):
                bad += 1
                by_field.setdefault((key[0], name), set()).add(key[1])
                if bad <= 20:
                    print(f"{key} {name}: recorded {fields.get(name)!r}, now {got.get(name)!r}")
    total = sum(len(v) for v in reference.values())
    print(f"{len(reference)} cycles, {total} fields: " + (f"{bad} differ" if bad else "all identical"))
    if summary:
        cycles = {name: sum(1 for k in reference if k[0] == name) for name, _ in reference}
        for (variant, name), which in sorted(by_field.items()):
            print(f"  {variant:20s} {name:40s} {len(which):3d}/{cycles[variant]} cycles (first {min(which)})")
    return bad


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("mode", choices=("record", "check"))
    parser.add_argument("path", type=Path)
    parser.add_argument("--summary", action="store_true", help="check: the differing fields per variant")
    args = parser.parse_args(argv)
    if args.mode == "record":
        results = run()
        with args.path.open("wb") as f:
            pickle.dump(results, f)
        print(f"recorded {len(results)} cycles to {args.path}")
        return 0
    return 1 if check(args.path, summary=args.summary) else 0


if __name__ == "__main__":
    sys.exit(main())
