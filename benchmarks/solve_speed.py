"""One calibrate solve's time: the in-process reference run of the shipped car over 1000 ft at
calibrate's tolerance (RTOL, atol RTOL/10, recorded at its steps), with the system's evaluation
schedule as shipped (the greedy order without the passes nothing reads) and with the greedy order
itself, best of ``--best``; and whether the two runs are bit for bit the same.

    python benchmarks/solve_speed.py [--best 7] [--track-length 1000]

The evaluation cache's byte comparison is in both columns (it is not switchable).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from topfuel.race.reference import simulate_reference
from topfuel.race.system import ComponentSystem
from topfuel.studies.calibrate import RTOL


def _best(n: int, length: float):
    best, res = float("inf"), None
    for _ in range(n):
        t0 = time.perf_counter()
        res = simulate_reference(None, track_length=length, rtol=RTOL, atol=RTOL * 0.1, sample=None)
        best = min(best, time.perf_counter() - t0)
    return best, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--best", type=int, default=7)
    ap.add_argument("--track-length", type=float, default=1000.0)
    a = ap.parse_args(argv)
    t_pruned, r_pruned = _best(a.best, a.track_length)
    prune = ComponentSystem._prune
    ComponentSystem._prune = lambda self, order, fresh: order
    try:
        t_greedy, r_greedy = _best(a.best, a.track_length)
    finally:
        ComponentSystem._prune = prune
    same = (r_pruned.signals.dtype == r_greedy.signals.dtype and len(r_pruned.signals) == len(r_greedy.signals)
            and all(np.array_equal(r_pruned.signals[n], r_greedy.signals[n]) for n in r_pruned.signals.dtype.names))
    print(f"{a.track_length:g} ft at rtol {RTOL:g}, {len(r_pruned.signals)} steps, best of {a.best}:")
    print(f"  greedy schedule  {t_greedy:.4f} s")
    print(f"  pruned (shipped) {t_pruned:.4f} s  ({1 - t_pruned / t_greedy:+.1%} quicker)")
    print(f"  the two runs bit for bit the same: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
