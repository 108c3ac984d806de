"""Benchmark (issue 13, session 7): first touch of fresh memory with numpy's huge pages
and with small ones, each in fresh children, alternately.

Each child allocates ``--gib`` GiB (``np.empty`` + ``fill``: every page faulted in) four
times, freeing it in between, and prints the four times; ``NUMPY_MADVISE_HUGEPAGE`` is 1 or
0 for it. Prints whether this machine's balloon reports free huge pages to the host
(``hazardmap.kernels.pages.reports_free_pages``: where it does, hazardmap computes on small
pages) and the medians of the first touch and of the touches after it. On a VM with free
page reporting the first touch on huge pages is several times slower than on small ones
(every fresh huge page is fresh host memory); elsewhere huge pages are usually faster.

Usage: ``python benchmarks/bench_pages.py [--rounds 3] [--gib 2]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

TOUCH = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    n = int(float(sys.argv[1]) * 2**30) // 4
    times = []
    for _ in range(4):
        t0 = time.perf_counter()
        a = np.empty(n, np.float32)
        a.fill(1.0)
        times.append(time.perf_counter() - t0)
        del a
    print(json.dumps(times))
    """
)


def touch(gib: float, huge: bool) -> list[float]:
    env = {**os.environ, "NUMPY_MADVISE_HUGEPAGE": "1" if huge else "0"}
    p = subprocess.run(
        [sys.executable, "-c", TOUCH, str(gib)], capture_output=True, text=True, env=env, check=True
    )
    times: list[float] = json.loads(p.stdout)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--gib", type=float, default=2.0)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from hazardmap.kernels.pages import reports_free_pages

    print(f"free page reporting of huge pages: {reports_free_pages()}")
    runs: dict[str, list[list[float]]] = {"huge": [], "small": []}
    for i in range(args.rounds):
        order = ["huge", "small"] if i % 2 == 0 else ["small", "huge"]
        for name in order:
            runs[name].append(touch(args.gib, name == "huge"))
            print(f"  round {i + 1} {name}: {', '.join(f'{t:.2f}' for t in runs[name][-1])} s")
    med = statistics.median
    for name, rs in runs.items():
        first, later = [r[0] for r in rs], [t for r in rs for t in r[1:]]
        print(
            f"{name} pages: first touch of {args.gib:g} GiB {med(first):.2f} s, "
            f"later {med(later):.2f} s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
