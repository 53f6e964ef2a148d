"""Campaign throughput, runs per second, both methods and the ROC.

``python benches/campaign_throughput.py [--runs N] [--seed S] [--workers W]
[--short]``: runs a campaign in memory (``memmae.campaign.run``, nothing
written) and prints its wall time and runs/s, in total and per worker.
``--short``: every run is a fault run of 120 s (no long healthy runs, the
campaign issue's reference); without it, the default campaign. Run it with
another build's Python path to compare builds side by side.
"""

from __future__ import annotations

import argparse
import time

from memmae.campaign import run, scenarios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=400)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--short", action="store_true", help="only fault runs of 120 s")
    a = ap.parse_args()
    if a.short:
        # the worker processes are forked from this one and keep the setting
        scenarios.LONG_SHARE = 0.0
    t0 = time.perf_counter()
    table = run(a.runs, seed=a.seed, methods=("memmae", "emmae"), workers=a.workers)
    wall = time.perf_counter() - t0
    assert len(table) == 2 * a.runs
    kind = "120 s fault runs" if a.short else "default campaign"
    print(
        f"{kind}: {a.runs} runs in {wall:.1f} s, {a.runs / wall:.1f} runs/s,"
        f" {a.runs / wall / a.workers:.1f} per worker ({a.workers} workers)"
    )


if __name__ == "__main__":
    main()
