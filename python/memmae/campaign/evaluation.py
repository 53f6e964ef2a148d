"""Scoring one run: simulate it, run every method on the mismatched
model, and reduce the outputs to one table row per method."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..estimators import CAUSE_OF_KIND, has_option, make_estimator
from ..metrics import CLEAR_GRACE_S, detection_metrics, last_decision
from ..simulation import simulate
from .scenarios import RunSpec, generate

__all__ = ["CAUSE_OF_KIND", "ROC_FALSE_ALARMS", "evaluate", "run_chunk"]

#: False-alarm settings of MEMMAE's test swept for the ROC curve.
ROC_FALSE_ALARMS = (0.3, 0.1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10)


def evaluate(spec: RunSpec, methods: Sequence[str]) -> list[dict[str, Any]]:
    """Simulates one run and scores each method on it (one row per method)."""
    t0 = time.process_time()
    run_ = simulate(spec.scenario, spec.plant(), seed=spec.sim_seed)
    sim_cpu = time.process_time() - t0
    model = spec.model()
    n = run_.wheel_count
    args = (run_.t, run_.gyro, run_.wheel_speed, run_.cmd)
    rows = []
    faults = spec.scenario.faults
    for method in methods:
        t1 = time.process_time()
        r = make_estimator(model, method).run(*args)
        flagged = r["flagged"]
        m = detection_metrics(run_.t, flagged, run_.faulty, faults)
        cpu = time.process_time() - t1
        per_fault = []
        for f in faults:
            hit = np.flatnonzero(
                (run_.t >= f.onset - 1e-9) & (run_.t < f.end) & flagged[:, f.wheel - 1]
            )
            found = last_decision(r["events"], f.wheel, f.onset, f.end + CLEAR_GRACE_S)
            decided = None if found is None else found[0][3]
            per_fault.append(
                {
                    "wheel": f.wheel,
                    "kind": f.kind,
                    "magnitude": f.magnitude,
                    "onset": f.onset,
                    "end": f.end,
                    "delay": float(run_.t[hit[0]] - f.onset) if len(hit) else None,
                    "cause_true": CAUSE_OF_KIND[f.kind],
                    "cause_decided": decided,
                }
            )
        roc = []
        if has_option(method, "false_alarm"):
            for alpha in ROC_FALSE_ALARMS:
                # the clearing level must stay above the flagging level
                clear = max(0.05, min(0.9, 2 * alpha))
                est = make_estimator(model, method, false_alarm=alpha, clear_level=clear)
                ra = est.run(*args)
                ma = detection_metrics(run_.t, ra["flagged"], run_.faulty, faults)
                roc.append(
                    {
                        "false_alarm": alpha,
                        "detected": sum(
                            1
                            for e in ma["events"]
                            for v in e["flagged_at"].values()
                            if v is not None
                        ),
                        "false_alarms": ma["false_alarms"],
                    }
                )
        rows.append(
            {
                "run": spec.index,
                "method": method,
                "sim_seed": spec.sim_seed,
                "preset": spec.preset,
                "wheels": n,
                "maneuver": spec.scenario.maneuver.kind,
                "n_faults": len({f.wheel for f in faults}),
                "fault_kinds": ",".join(sorted({f.kind for f in faults})),
                "intermittent": len(faults) > len({f.wheel for f in faults}),
                "inertia_scale": json.dumps(spec.inertia_scale),
                "friction_scale": json.dumps(spec.friction_scale),
                "gyro_bias": json.dumps(spec.gyro_bias),
                "faults": json.dumps(per_fault),
                "roc": json.dumps(roc),
                "max_delay": m["max_delay"],
                "missed": m["missed"],
                "false_alarms": m["false_alarms"],
                "healthy_hours": m["healthy_hours"],
                "isolation_accuracy": m["isolation_accuracy"],
                "ekf_steps": int(np.asarray(r["ekf_steps"]).sum()),
                "cpu_s": cpu + sim_cpu,
            }
        )
    return rows


def run_chunk(seed: int, start: int, stop: int, methods: tuple[str, ...]) -> list[dict[str, Any]]:
    """Runs ``start .. stop - 1`` (a worker's task)."""
    rows: list[dict[str, Any]] = []
    for i in range(start, stop):
        rows.extend(evaluate(generate(seed, i), methods))
    return rows
