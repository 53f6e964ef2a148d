"""The Basilisk validation table: memmae on a second simulator's data.

``.venv-basilisk/bin/python -m memmae.basilisk_validation --out DIR``
(``make basilisk-validation``; not part of ``make test``) flies 20 Basilisk
runs of our design with memmae in the loop (observing only), on the
reference triad and the 4-wheel pyramid: four healthy flights (5 h in
all) and, per spacecraft, a dead, a weak (gain), a biased, a viscous and
a Coulomb wheel, two simultaneous faults, an intermittent and a persistent
one. MEMMAE is scored on what the module decided in the loop, EMMAE on the
same logged telemetry (``memmae.diagnose(..., "emmae")``). Per fault:
detection delay, the cause decided and its size error; per method: false
alarms per healthy wheel-hour; all as the campaigns score them
(:mod:`memmae.metrics`: the last cause decided while the fault acts; the
K ratio's absolute error, the relative error of ``b``, ``c`` and bias). Writes
``DIR/validation.md`` and ``DIR/validation.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import diagnose
from .basilisk import build
from .config import SpacecraftConfig
from .estimators import CAUSE_OF_KIND
from .metrics import detection_metrics, final_diagnosis, size_error
from .scenarios import FaultSpec, Maneuver


@dataclass(frozen=True)
class Run:
    """One Basilisk flight of the validation."""

    name: str
    preset: str
    maneuver: Maneuver
    faults: tuple[FaultSpec, ...]
    duration: float


def runs() -> list[Run]:
    """The 20 flights."""
    sine = Maneuver()
    hold = Maneuver.target(40.0, -60.0, 80.0)
    out = [
        Run("healthy triad sinusoid", "reference", sine, (), 5400.0),
        Run("healthy triad hold", "reference", hold, (), 5400.0),
        Run("healthy pyramid sinusoid", "pyramid4", sine, (), 3600.0),
        Run("healthy pyramid hold", "pyramid4", hold, (), 3600.0),
    ]
    for preset, label in (("reference", "triad"), ("pyramid4", "pyramid")):
        faults = {
            "dead": (FaultSpec(1, "dead", 30.0, 60.0),),
            "gain 0.5": (FaultSpec(2, "gain", 30.0, 90.0, 0.5),),
            "bias 0.03 N m": (FaultSpec(3, "bias", 30.0, 90.0, 0.03),),
            "viscous 4e-4, persistent": (FaultSpec(1, "viscous", 20.0, None, 4e-4),),
            "coulomb 0.02 N m": (FaultSpec(2, "coulomb", 30.0, 90.0, 0.02),),
            "simultaneous dead + bias": (
                FaultSpec(1, "dead", 40.0, 80.0),
                FaultSpec(2, "bias", 40.0, 80.0, 0.02),
            ),
            "intermittent gain 0.3": (
                FaultSpec(3, "gain", 20.0, 40.0, 0.3),
                FaultSpec(3, "gain", 60.0, 80.0, 0.3),
            ),
            "dead, persistent": (FaultSpec(2, "dead", 50.0, None),),
        }
        for name, fs in faults.items():
            out.append(Run(f"{label} {name}", preset, sine, fs, 120.0))
    return out


def _score(
    run: Run,
    t: np.ndarray,
    flagged: np.ndarray,
    faulty: np.ndarray,
    events: list[tuple],
    config: SpacecraftConfig,
) -> dict[str, Any]:
    """The campaign's metrics (:mod:`memmae.metrics`) of one method on one run."""
    detection = detection_metrics(t, flagged, faulty, run.faults)
    faults = []
    for f in run.faults:
        end = np.inf if f.end is None else f.end
        hit = np.flatnonzero((t >= f.onset - 1e-9) & (t < end) & flagged[:, f.wheel - 1])
        found = final_diagnosis({"events": events}, f.wheel, f.onset, end, end)
        cause = None if found is None else found[0][3]
        error = None
        if found is not None and cause == CAUSE_OF_KIND[f.kind]:
            wheel = config.wheels[f.wheel - 1]
            # the plant's friction is the model's: no friction-model error
            error, _ = size_error(f, wheel, found[2], found[3], 0.0)
        faults.append(
            {
                "wheel": f.wheel,
                "kind": f.kind,
                "magnitude": f.magnitude,
                "onset": f.onset,
                "end": f.end,
                "delay": float(t[hit[0]] - f.onset) if len(hit) else None,
                "cause_true": CAUSE_OF_KIND[f.kind],
                "cause_decided": cause,
                "size_error": error,
            }
        )
    return {
        "faults": faults,
        "false_alarms": detection["false_alarms"],
        "healthy_hours": detection["healthy_hours"],
    }


def validate(out: Path, seed: int = 0) -> dict[str, Any]:
    """Flies every run and writes the table; returns what it wrote."""
    results = []
    for k, run in enumerate(runs()):
        t0 = time.perf_counter()
        flight = build(run.preset, run.maneuver, run.faults, run.duration, seed=seed + k).run()
        frame = flight.memmae.telemetry_frame()
        t = frame["t"].to_numpy()
        truth = flight.truth_frame()
        faulty = truth[[f"rw{i + 1}_faulty" for i in range(flight.config.wheel_count)]]
        faulty = faulty.to_numpy(dtype=bool)
        mem_flagged = np.array([r["flagged"] for r in flight.memmae.reports], dtype=bool)
        emmae = diagnose(frame, flight.config, "emmae")
        emm_flagged = np.asarray(emmae.result["flagged"], dtype=bool)
        results.append(
            {
                "run": run.name,
                "preset": run.preset,
                "duration": run.duration,
                "memmae": _score(run, t, mem_flagged, faulty, flight.memmae.events, flight.config),
                "emmae": _score(run, t, emm_flagged, faulty, emmae.events, flight.config),
                "wall_s": time.perf_counter() - t0,
            }
        )
        print(f"{run.name}: {results[-1]['wall_s']:.1f} s", file=sys.stderr)
    summary = {}
    for method in ("memmae", "emmae"):
        fs = [f for r in results for f in r[method]["faults"]]
        delays = [f["delay"] for f in fs if f["delay"] is not None]
        hours = sum(r[method]["healthy_hours"] for r in results)
        alarms = sum(r[method]["false_alarms"] for r in results)
        right = [f for f in fs if f["cause_decided"] == f["cause_true"]]
        summary[method] = {
            "faults": len(fs),
            "detected": len(delays),
            "median_delay": float(np.median(delays)) if delays else None,
            "max_delay": max(delays) if delays else None,
            "false_alarms": alarms,
            "healthy_wheel_hours": hours,
            "cause_right": len(right),
        }
    doc = {"runs": results, "summary": summary}
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "validation.md").write_text(_markdown(doc))
    return doc


def _fmt(v: Any, spec: str) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _markdown(doc: dict[str, Any]) -> str:
    lines = [
        "# memmae on Basilisk (bsk 2.12.1)",
        "",
        "| run | fault | MEMMAE delay (s) | cause (true) | size error | EMMAE delay (s) |",
        "|---|---|---|---|---|---|",
    ]
    for r in doc["runs"]:
        if not r["memmae"]["faults"]:
            m, e = r["memmae"], r["emmae"]
            lines.append(
                f"| {r['run']} | none ({m['healthy_hours']:.1f} wheel-h) | false alarms "
                f"{m['false_alarms']} | | | false alarms {e['false_alarms']} |"
            )
        for fm, fe in zip(r["memmae"]["faults"], r["emmae"]["faults"], strict=True):
            end = "end" if fm["end"] is None else f"{fm['end']:g}"
            mag = "" if fm["kind"] == "dead" else f" {fm['magnitude']:g}"
            lines.append(
                f"| {r['run']} | RW{fm['wheel']} {fm['kind']}{mag} {fm['onset']:g}-{end} s | "
                f"{_fmt(fm['delay'], '.1f')} | {fm['cause_decided'] or '-'} ({fm['cause_true']}) | "
                f"{_fmt(fm['size_error'], '.2f')} | {_fmt(fe['delay'], '.1f')} |"
            )
    lines += [
        "",
        "| method | faults detected | median / max delay (s) "
        "| false alarms in healthy wheel-hours | causes right |",
        "|---|---|---|---|---|",
    ]
    for method, s in doc["summary"].items():
        lines.append(
            f"| {method.upper()} | {s['detected']} of {s['faults']} | "
            f"{_fmt(s['median_delay'], '.1f')} / {_fmt(s['max_delay'], '.1f')} | "
            f"{s['false_alarms']} in {s['healthy_wheel_hours']:.1f} | "
            + (f"{s['cause_right']} of {s['faults']}" if method == "memmae" else "-")
            + " |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The command line."""
    p = argparse.ArgumentParser(prog="python -m memmae.basilisk_validation")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    args = p.parse_args(argv)
    doc = validate(args.out, args.seed)
    print((args.out / "validation.md").read_text())
    return 0 if doc else 1


if __name__ == "__main__":
    sys.exit(main())
