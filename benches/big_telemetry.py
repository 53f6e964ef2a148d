"""A large telemetry file diagnosed in bounded memory (``make bigfile``).

Simulates the detection scenario long enough for a CSV of ``--megabytes``
(the 3-wheel reference spacecraft at 10 Hz with attitude, about 280 bytes a
row), then runs ``memmae diagnose`` on it in a child process and reports
its peak resident memory (``ru_maxrss`` of the child) and wall time, beside
the file size. ``DIR/bigfile.json`` holds the figures.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import memmae

ROW_BYTES = 280  # about, for the 3-wheel reference telemetry with q1..q4


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--megabytes", type=float, default=200.0)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    tel = args.out / "telemetry.csv"
    cfg = args.out / "spacecraft.toml"
    target = args.megabytes * 1e6
    if not tel.exists() or abs(tel.stat().st_size - target) > 0.1 * target:
        seconds = target / ROW_BYTES * 0.1
        run = memmae.simulate(
            memmae.get_scenario("detection"),
            memmae.SpacecraftConfig.reference(),
            seed=0,
            duration=seconds,
        )
        run.write(args.out)
        del run
    size = tel.stat().st_size
    t0 = time.perf_counter()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "memmae",
            "diagnose",
            str(tel),
            "--config",
            str(cfg),
            "--out",
            str(args.out / "diagnosis"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    rows = sum(1 for _ in tel.open()) - 1
    res = {
        "file_mb": size / 1e6,
        "rows": rows,
        "exit": r.returncode,
        "peak_rss_mb": peak_mb,
        "wall_s": wall,
        "rows_per_s": rows / wall,
        "summary_tail": r.stdout.strip().splitlines()[-3:],
        "stderr": r.stderr.strip(),
    }
    (args.out / "bigfile.json").write_text(json.dumps(res, indent=2) + "\n")
    print(
        f"{size / 1e6:.0f} MB, {rows} rows: memmae diagnose exit {r.returncode}, "
        f"peak RSS {peak_mb:.0f} MB, {wall:.1f} s ({rows / wall:.0f} rows/s)"
    )
    return r.returncode


if __name__ == "__main__":
    sys.exit(main())
