"""Run every benchmark of the repository, one process each (`make bench`), and print their tables.

Each ``benchmarks/bench_*.py`` is a plain script (``python -m benchmarks.<name>``); this runs them in turn so that
one's threads, caches or sockets do not disturb the next. The machine's load average is printed before each,
since every number here is a wall-clock time on a shared 2-core machine.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path


def main() -> int:
    here = Path(__file__).resolve().parent
    names = sorted(p.stem for p in here.glob("bench_*.py"))
    if len(sys.argv) > 1:
        names = [n for n in names if any(a in n for a in sys.argv[1:])]
    failed = []
    for name in names:
        load = os.getloadavg()
        print(f"\n=== {name}  (load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, "-m", f"benchmarks.{name}"], cwd=here.parent)
        print(f"--- {name}: exit {rc}, {time.perf_counter() - t0:.1f} s", flush=True)
        if rc != 0:
            failed.append(name)
    if failed:
        print("failed:", ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
