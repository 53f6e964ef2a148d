"""Soak test: long healthy flights with defective telemetry.

``python -m memmae.soak --wheel-hours 1000 --out DIR`` (``make soak``)
flies healthy 2-hour runs of the campaign's spacecraft and maneuvers with
the campaign's model mismatch (friction off by up to 50 %, inertia by 10 %,
a gyro bias), injects telemetry defects at random, runs MEMMAE on the
mismatched model and counts false alarms and what the estimator's screen
rejected. Defects, each at least ``SEPARATION`` samples from the next so
every one can be accounted for:

- **gap**: 1 to 6000 rows removed (0.1 s to 10 min);
- **spike**: one channel replaced by a wild value (beyond the sensor's
  range or the plant's largest one-sample change; sometimes infinite);
- **dropout**: 1 to 20 rows with NaN in one channel or the whole row;
- **stuck**: one channel frozen at its value for 2 to 100 samples.

Expected counts: every spike is rejected once (out of range or jump); a
stuck window of ``L`` repeats is rejected ``L - stuck_samples + 1`` times;
every interruption longer than ``gap_samples`` samples (gaps, dropouts, the
rejected part of a stuck window) is one restart. ``DIR/soak.json`` holds the
injected and counted figures, the false alarms and the wheel-hours. With
``--fdir on`` the flights have FDIR in the loop (MEMMAE and the recovery
step) and their reconfigurations are counted: on healthy flights there must
be none.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["inject", "main", "soak", "soak_run"]

#: Length of a soak run, s.
DURATION = 7200.0
#: Smallest distance between two defects, samples.
SEPARATION = 40
#: Mean number of defects of each kind per run.
RATES = {"gap": 3.0, "spike": 10.0, "dropout": 10.0, "stuck": 5.0}


@dataclasses.dataclass
class Defects:
    """What was injected into one run."""

    gaps: int = 0
    gap_restarts: int = 0
    spikes: int = 0
    dropouts: int = 0
    dropout_restarts: int = 0
    stuck_windows: int = 0
    stuck_rejections: int = 0
    stuck_restarts: int = 0


def inject(
    t: np.ndarray,
    gyro: np.ndarray,
    speed: np.ndarray,
    cmd: np.ndarray,
    rng: np.random.Generator,
    stuck_samples: int = 2,
    gap_samples: float = 5.0,
) -> tuple[tuple[np.ndarray, ...], Defects]:
    """Defective copies of the telemetry arrays and what was done to them."""
    gyro, speed = gyro.copy(), speed.copy()
    rows = len(t)
    n = speed.shape[1]
    kinds = [k for k, rate in RATES.items() for _ in range(int(rng.poisson(rate)))]
    rng.shuffle(kinds)
    # defect sites, in order, at least SEPARATION apart (and clear of the ends)
    slots = max(rows // (SEPARATION + 100) - 2, 0)
    sites = np.sort(rng.choice(np.arange(1, slots), size=min(len(kinds), slots - 1), replace=False))
    d = Defects()
    keep = np.ones(rows, dtype=bool)
    channels = 3 + n

    def channel_view(c: int) -> tuple[np.ndarray, int]:
        return (gyro, c) if c < 3 else (speed, c - 3)

    free = 0  # the first row a defect may start at
    for kind, slot in zip(kinds, sites, strict=False):
        k = int(slot) * (SEPARATION + 100) + int(rng.integers(0, 50))
        if k < free:  # inside or just after a long gap: not injected
            continue
        if kind == "gap":
            m = int(np.exp(rng.uniform(0.0, np.log(6000.0))))
            m = min(m, rows - k - SEPARATION - 1)
            keep[k : k + m] = False
            free = k + m + SEPARATION
            d.gaps += 1
            d.gap_restarts += int(m + 1 > gap_samples)
        elif kind == "spike":
            c = int(rng.integers(0, channels))
            arr, j = channel_view(c)
            # added to the true value: beyond the plant's largest one-sample
            # change (0.02 rad/s body, 5 rad/s wheel), moderate (within the
            # sensor's range) or wild (up to 1e300, or infinite)
            low = 0.5 if c < 3 else 20.0
            u = rng.random()
            if u < 0.1:
                value = math.inf
            elif u < 0.55:
                value = math.exp(rng.uniform(math.log(low), math.log(10 * low)))
            else:
                value = math.exp(rng.uniform(math.log(low), math.log(1e300)))
            arr[k, j] += value * (1.0 if rng.random() < 0.5 else -1.0)
            d.spikes += 1
        elif kind == "dropout":
            length = int(rng.integers(1, 21))
            if rng.random() < 0.5:
                gyro[k : k + length] = np.nan
            else:
                arr, j = channel_view(int(rng.integers(0, channels)))
                arr[k : k + length, j] = np.nan
            d.dropouts += 1
            d.dropout_restarts += int(length + 1 > gap_samples)
        else:
            repeats = int(rng.integers(2, 101))
            arr, j = channel_view(int(rng.integers(0, channels)))
            arr[k + 1 : k + 1 + repeats, j] = arr[k, j]
            d.stuck_windows += 1
            rejected = max(repeats - stuck_samples + 2, 0) if stuck_samples else 0
            d.stuck_rejections += rejected
            d.stuck_restarts += int(rejected + 1 > gap_samples)
    return (t[keep], gyro[keep], speed[keep], cmd[keep]), d


def soak_run(seed: int, index: int, fdir: bool = False) -> dict[str, Any]:
    """One 2-hour healthy run with defects: counts and false alarms."""
    from .campaign.scenarios import generate
    from .estimators import make_estimator
    from .simulation import simulate

    spec = generate(seed, index)
    scenario = dataclasses.replace(spec.scenario, faults=(), duration=DURATION)
    plant = spec.plant()
    run = simulate(scenario, plant, seed=spec.sim_seed, fdir=fdir)
    model = spec.model()
    rng = np.random.default_rng([seed, index, 7])
    (t, gyro, speed, cmd), injected = inject(
        run.t,
        run.gyro,
        run.wheel_speed,
        run.cmd,
        rng,
        int(model.sensors.stuck_samples),
        model.sensors.gap_samples,
    )
    est = make_estimator(model, "memmae")
    r = est.run(t, gyro, speed, cmd)
    flags = sum(1 for e in r["events"] if e[2] == "flagged")
    statistic = r["statistic"]
    return {
        "run": index,
        "wheels": run.wheel_count,
        "hours": (len(t) - 1) * plant.sensors.dt / 3600.0,
        "false_alarms": flags,
        "largest_ratio": float(np.nanmax(statistic / r["threshold"])),
        "nonfinite_statistic": int((~np.isfinite(statistic)).sum()),
        "reconfigurations": len(run.reconfigurations()),
        "injected": dataclasses.asdict(injected),
        "counted": dict(est.screen_counts),
    }


def soak(
    wheel_hours: float,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    fdir: bool = False,
) -> dict[str, Any]:
    """Runs enough soak runs for ``wheel_hours`` of healthy wheels; the summary."""
    runs: list[dict[str, Any]] = []
    done = 0.0
    index = 0
    workers = workers or os.cpu_count() or 1
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=wheel_hours, unit="wheel-h", disable=None)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        while done < wheel_hours:
            batch = [pool.submit(soak_run, seed, index + k, fdir) for k in range(2 * workers)]
            index += len(batch)
            for fut in batch:
                row = fut.result()
                runs.append(row)
                wh = row["wheels"] * row["hours"]
                done += wh
                if bar is not None:
                    bar.update(wh)
    if bar is not None:
        bar.close()
    inj = {k: sum(r["injected"][k] for r in runs) for k in runs[0]["injected"]}
    cnt = {k: sum(r["counted"][k] for r in runs) for k in runs[0]["counted"]}
    expected_rejected = inj["spikes"] + inj["stuck_rejections"]
    expected_restarts = inj["gap_restarts"] + inj["dropout_restarts"] + inj["stuck_restarts"]
    return {
        "seed": seed,
        "runs": len(runs),
        "wheel_hours": done,
        "false_alarms": sum(r["false_alarms"] for r in runs),
        "fdir": fdir,
        "reconfigurations": sum(r["reconfigurations"] for r in runs),
        "largest_statistic_over_threshold": max(r["largest_ratio"] for r in runs),
        "nonfinite_statistic_samples": sum(r["nonfinite_statistic"] for r in runs),
        "injected": inj,
        "counted": cnt,
        "accounted": {
            "spikes": {"injected": inj["spikes"], "rejected": cnt["out_of_range"] + cnt["jumps"]},
            "stuck": {"expected_rejections": inj["stuck_rejections"], "rejected": cnt["stuck"]},
            "rejected_samples": {"expected": expected_rejected, "counted": cnt["rejected_samples"]},
            "restarts": {"expected": expected_restarts, "counted": cnt["restarts"]},
        },
        "per_run": runs,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m memmae.soak``."""
    p = argparse.ArgumentParser(prog="python -m memmae.soak", description=__doc__.split("\n")[0])
    p.add_argument("--wheel-hours", type=float, default=1000.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument(
        "--fdir",
        choices=["on", "off"],
        default="off",
        help="fly with FDIR in the loop and count its reconfigurations (must be 0)",
    )
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    s = soak(args.wheel_hours, args.seed, args.workers, fdir=args.fdir == "on")
    s["wall_s"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "soak.json").write_text(json.dumps(s, indent=2) + "\n")
    a = s["accounted"]
    print(
        f"{s['runs']} runs, {s['wheel_hours']:.0f} healthy wheel-hours: "
        f"{s['false_alarms']} false alarms, {s['reconfigurations']} FDIR reconfigurations "
        f"(fdir {'on' if s['fdir'] else 'off'}; largest statistic/threshold "
        f"{s['largest_statistic_over_threshold']:.2f}); spikes {a['spikes']['injected']} "
        f"injected / {a['spikes']['rejected']} rejected; stuck rejections "
        f"{a['stuck']['expected_rejections']} expected / {a['stuck']['rejected']}; restarts "
        f"{a['restarts']['expected']} expected / {a['restarts']['counted']}; "
        f"{s['wall_s']:.0f} s -> {args.out / 'soak.json'}"
    )
    ok = (
        s["false_alarms"] == 0
        and s["reconfigurations"] == 0
        and all(len(set(v.values())) == 1 for v in a.values())
    )
    return 0 if ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
