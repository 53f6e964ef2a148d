"""EMMAE's batch ``run()`` per sample on the comparison scenario, best of N.

``python benches/emmae_run.py [--reps N]``: the 4-filter and the 13-filter
banks over the paper's comparison run (seed 0), each timed ``N`` times
(default 15) from a fresh estimator, and the best per-sample time printed
in microseconds. Run it with another build's Python path, alternating, to
compare builds side by side on one machine.
"""

from __future__ import annotations

import argparse
import time

from memmae.config import SpacecraftConfig
from memmae.estimators import make_estimator
from memmae.scenarios import get_scenario
from memmae.simulation import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    args = ap.parse_args()
    cfg = SpacecraftConfig.reference()
    run = simulate(get_scenario("comparison"), cfg, seed=0)
    data = (run.t, run.gyro, run.wheel_speed, run.cmd)
    for method in ("emmae", "emmae-full"):
        best = float("inf")
        for _ in range(args.reps):
            est = make_estimator(cfg, method)
            t0 = time.perf_counter()
            est.run(*data)
            best = min(best, time.perf_counter() - t0)
        print(f"{method}: {best / len(run.t) * 1e6:.3f} us per sample (best of {args.reps})")


if __name__ == "__main__":
    main()
