"""Scoring one run: simulate it, run every method on the mismatched
model, and reduce the outputs to one table row per method."""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..estimators import CAUSE_OF_KIND, detection_sweep, make_estimator
from ..metrics import (
    CLEAR_GRACE_S,
    CLEAR_WINDOW_S,
    OBSERVABLE,
    cause_correct,
    clear_delay,
    detection_metrics,
    episode_counts,
    fault_scores,
    final_diagnosis,
    observability,
    observability_class,
    rest_share,
    roc_counts,
    sample_interval,
    separable,
    size_error,
)
from ..simulation import simulate
from .scenarios import FRICTION_ERROR, RunSpec, generate

__all__ = ["CAUSE_OF_KIND", "ROC_RATES", "evaluate", "run_chunk"]

#: False-alarm rate settings (per wheel-hour) of MEMMAE's test swept for the ROC.
ROC_RATES = (10.0, 1.0, 1e-2, 1e-4, 1e-6, 1e-8)


def _truth(run_: Any, plant: Any, f: Any, threshold: float, dt: float) -> dict[str, Any]:
    """What the simulator's truth says of fault ``f``, whatever the method:
    observability score and class, rest share, separable cause pairs, and
    the delays of an ideal step 1 at ``threshold`` noise floors, knowing
    the friction exactly and knowing it to the campaign's friction error
    (``dt``: the run's sample interval)."""
    wheel = plant.wheels[f.wheel - 1]
    speed = run_.wheel_speed_true[:, f.wheel - 1]
    cmd = run_.cmd[:, f.wheel - 1]
    args = (
        run_.t,
        f,
        wheel,
        plant.sign_eps,
        plant.sensors.wheel_speed_noise,
        speed,
        cmd,
        FRICTION_ERROR,
    )
    scores = fault_scores(*args, threshold, dt=dt)
    # excited after its end: the same fault, had it gone on for the 3 s
    # after its end, would have been observable on the wheel's trajectory
    # (undefined, like a persistent fault's, when those 3 s run past the
    # end of the run: whether it clears in time cannot be seen)
    excited = None
    if f.end is not None and f.end + CLEAR_WINDOW_S <= run_.t[-1] + 1e-9:
        after = dataclasses.replace(f, onset=f.end, end=f.end + CLEAR_WINDOW_S)
        excited = observability(run_.t, after, *args[2:], dt=dt) >= OBSERVABLE
    return {
        "separable": separable(run_.t, f, wheel, speed, cmd),
        "observability": scores.observability,
        "observability_class": observability_class(scores.observability),
        "observability_literal": scores.observability_literal,
        "observability_literal_class": observability_class(scores.observability_literal),
        "excited_after_end": excited,
        "rest_share": rest_share(run_.t, f, wheel, speed, cmd, FRICTION_ERROR),
        "ideal_delay": scores.ideal_delay,
        "allowance_ideal_delay": scores.allowance_ideal_delay,
        "persistent": f.end is None,
    }


def _pointing(spec: RunSpec, plant: Any, run_: Any) -> list[dict[str, Any]]:
    """Per fault, the pointing error (RMS and peak, deg, from the onset to
    the fault's end or the run's) without recovery (this run) and with FDIR
    in the loop (the same run flown again with ``fdir=True``)."""
    from ..fdir import pointing_error_deg

    flown = simulate(spec.scenario, plant, seed=spec.sim_seed, fdir=True)
    maneuver = spec.scenario.maneuver
    errs = {
        "without": pointing_error_deg(run_, maneuver),
        "with": pointing_error_deg(flown, maneuver),
    }
    out = []
    for f in spec.scenario.faults:
        end = np.inf if f.end is None else f.end
        w = (run_.t >= f.onset - 1e-9) & (run_.t < end)
        entry: dict[str, Any] = {"reconfigurations": len(flown.reconfigurations())}
        for k, e in errs.items():
            entry[f"pointing_rms_deg_{k}_fdir"] = float(np.sqrt(np.mean(e[w] ** 2)))
            entry[f"pointing_peak_deg_{k}_fdir"] = float(e[w].max())
        out.append(entry)
    return out


def evaluate(spec: RunSpec, methods: Sequence[str], fdir: bool = False) -> list[dict[str, Any]]:
    """Simulates one run and scores each method on it (one row per method);
    ``fdir`` also flies it with FDIR in the loop and adds each fault's
    pointing error with and without recovery (to MEMMAE's row)."""
    t0 = time.process_time()
    plant = spec.plant()
    run_ = simulate(spec.scenario, plant, seed=spec.sim_seed)
    sim_cpu = time.process_time() - t0
    pointing = _pointing(spec, plant, run_) if fdir and spec.scenario.faults else None
    model = spec.model(plant)
    n = run_.wheel_count
    args = (run_.t, run_.gyro, run_.wheel_speed, run_.cmd)
    rows = []
    faults = spec.scenario.faults
    results = {}
    for method in methods:
        t1 = time.process_time()
        results[method] = (make_estimator(model, method).run(*args), time.process_time() - t1)
    # the step-1 threshold of the default detector on this spacecraft (the
    # same on every row and wheel of a MEMMAE run)
    if "memmae" in results:
        threshold = float(results["memmae"][0]["threshold"][0, 0])
    else:
        first = make_estimator(model, "memmae").step(*(a[0] for a in args))
        threshold = float(first.threshold[0])
    dt = sample_interval(run_.t)
    truths = [_truth(run_, plant, f, threshold, dt) for f in faults]
    for method in methods:
        t1 = time.process_time()
        r, cpu = results[method]
        flagged = r["flagged"]
        m = detection_metrics(run_.t, flagged, run_.faulty, faults, dt=dt)
        cpu += time.process_time() - t1
        per_fault = []
        for j, (f, truth) in enumerate(zip(faults, truths, strict=False)):
            sep = truth["separable"]
            end = np.inf if f.end is None else f.end
            hit = np.flatnonzero(
                (run_.t >= f.onset - 1e-9) & (run_.t < end) & flagged[:, f.wheel - 1]
            )
            clears, reflags = episode_counts(run_.t, flagged[:, f.wheel - 1], f)
            at_end, cleared_after = clear_delay(run_.t, flagged[:, f.wheel - 1], f)
            stop = run_.t[-1] + 1.0 if f.end is None else f.end + CLEAR_GRACE_S
            found = final_diagnosis(r, f.wheel, f.onset, stop, end)
            decided = None if found is None else found[0][3]
            delay = float(run_.t[hit[0]] - f.onset) if len(hit) else None
            estimate, std = (None, None) if found is None else found[2:]
            err, within = size_error(
                f, plant.wheels[f.wheel - 1], estimate, std, spec.friction_error[f.wheel - 1]
            )
            per_fault.append(
                {
                    "wheel": f.wheel,
                    "kind": f.kind,
                    "magnitude": f.magnitude,
                    "onset": f.onset,
                    "end": f.end,
                    "delay": delay,
                    "cause_true": CAUSE_OF_KIND[f.kind],
                    "cause_decided": decided,
                    "cause_correct": cause_correct(decided, CAUSE_OF_KIND[f.kind], sep),
                    "decide_time": None
                    if found is None or delay is None
                    else float(found[1] - (f.onset + delay)),
                    "estimate": estimate,
                    "estimate_std": std,
                    # only a single decided cause that is the true one is sized
                    "size_error": err if decided == CAUSE_OF_KIND[f.kind] else None,
                    "within_2_sigma": within if decided == CAUSE_OF_KIND[f.kind] else None,
                    **truth,
                    "clears_while_active": clears,
                    "reflags": reflags,
                    "flagged_at_end": at_end,
                    "clear_delay": cleared_after,
                    **(pointing[j] if pointing is not None and method == "memmae" else {}),
                }
            )
        roc = []
        if method == "memmae":
            # step 1 alone at every setting, in one pass: the flags of the
            # full method at each setting were it to clear on step 1's
            # evidence alone (clear_on_decision = 0), no bank cost
            sweep = detection_sweep(model, ROC_RATES, *args)
            for rate, (detected, false_alarms) in zip(
                ROC_RATES, roc_counts(run_.t, sweep, run_.faulty, faults), strict=True
            ):
                roc.append(
                    {
                        "false_alarm_rate_setting": rate,
                        "detected": detected,
                        "false_alarms": false_alarms,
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
                "friction_error": json.dumps(spec.friction_error),
                "duration": spec.scenario.duration,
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


def run_chunk(
    seed: int, start: int, stop: int, methods: tuple[str, ...], fdir: bool = False
) -> list[dict[str, Any]]:
    """Runs ``start .. stop - 1`` (a worker's task)."""
    rows: list[dict[str, Any]] = []
    for i in range(start, stop):
        rows.extend(evaluate(generate(seed, i), methods, fdir))
    return rows
