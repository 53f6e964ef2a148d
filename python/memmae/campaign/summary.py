"""``summary.json``: detection, false alarms, causes and the ROC, per
method and fault kind, from the ``runs`` table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..estimators import names_causes
from ..metrics import CLEAR_WINDOW_S

__all__ = ["summarize", "write_outputs"]


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def _detection(fs: list[dict[str, Any]]) -> dict[str, Any]:
    delays = [f["delay"] for f in fs if f["delay"] is not None]
    # the ideal step 1's delays on the faults this method detected (the
    # same faults as its own delays; runs.parquet of older versions lack them)
    ideal = [f.get("ideal_delay") for f in fs if f["delay"] is not None]
    ideal = [v for v in ideal if v is not None]
    return {
        "faults": len(fs),
        "detection_rate": len(delays) / len(fs) if fs else None,
        "median_delay": _percentile(delays, 50),
        "p95_delay": _percentile(delays, 95),
        "ideal_median_delay": _percentile(ideal, 50),
        "ideal_p95_delay": _percentile(ideal, 95),
    }


#: Per kind, how a fault's size grows with its magnitude (so "smallest size
#: detected" reads in the scenario's own units: gain the factor alpha on K,
#: the largest alpha; the others the magnitude's absolute value).
_SEVERITY = {
    "gain": lambda m: 1.0 - m,
    "bias": abs,
    "viscous": abs,
    "coulomb": abs,
}

#: Detection probability at which the smallest detectable size is read.
MIN_DETECTABLE_PROBABILITY = 0.9


def min_detectable(faults: list[dict[str, Any]], kind: str) -> float | None:
    """The smallest size ``s`` (in the magnitude's units) such that faults of
    ``kind`` at least as severe as ``s`` are detected at a rate of at least
    0.9; ``None`` if no such size (or no faults)."""
    sev = _SEVERITY[kind]
    fs = sorted((f for f in faults if f["kind"] == kind), key=lambda f: -sev(f["magnitude"]))
    best = None
    detected = 0
    for i, f in enumerate(fs, start=1):
        detected += f["delay"] is not None
        if detected / i >= MIN_DETECTABLE_PROBABILITY:
            best = f["magnitude"] if kind == "gain" else abs(f["magnitude"])
    return best


def _ended(fs: list[dict[str, Any]]) -> dict[str, Any]:
    """Faults that end: how many were still flagged at their end, how many
    of those cleared (within 3 s), and how soon after the end; and the same
    for those whose wheel was excited after the end (the fault, had it gone
    on for 3 s, would have been observable), where a clear is due."""
    delays = [f["clear_delay"] for f in fs if f.get("clear_delay") is not None]
    excited = [f for f in fs if f.get("flagged_at_end") and f.get("excited_after_end")]
    return {
        "faults": len(fs),
        "flagged_at_end": sum(1 for f in fs if f.get("flagged_at_end")),
        "cleared": len(delays),
        "cleared_within_3s": sum(1 for d in delays if d <= CLEAR_WINDOW_S),
        "median_clear_delay": _percentile(delays, 50),
        "p95_clear_delay": _percentile(delays, 95),
        "flagged_at_end_excited": len(excited),
        "excited_cleared_within_3s": sum(
            1
            for f in excited
            if f.get("clear_delay") is not None and f["clear_delay"] <= CLEAR_WINDOW_S
        ),
    }


def _diagnosis(detected: list[dict[str, Any]]) -> dict[str, Any]:
    """Step 2 on detected faults: cause accuracy (the metrics docs: the true cause, or
    an unseparated pair holding it), the share decided as a set, time from
    the flag to the final decision, size error median and p95 (the metrics docs), and
    the share of sized decisions whose truth is within two stated sigmas."""
    n = len(detected)
    correct = sum(
        1 for f in detected if f.get("cause_correct", f["cause_decided"] == f["cause_true"])
    )
    times = [f["decide_time"] for f in detected if f.get("decide_time") is not None]
    errors = [f["size_error"] for f in detected if f.get("size_error") is not None]
    within = [f["within_2_sigma"] for f in detected if f.get("within_2_sigma") is not None]
    return {
        "cause_accuracy": correct / n if n else None,
        "cause_ambiguous": sum(
            1 for f in detected if f["cause_decided"] and "|" in f["cause_decided"]
        )
        / n
        if n
        else None,
        "decide_time_median": _percentile(times, 50),
        "size_error_median": _percentile(errors, 50),
        "size_error_p95": _percentile(errors, 95),
        "sigma_coverage": sum(within) / len(within) if within else None,
    }


def _quantiles(v: Any) -> dict[str, float]:
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(np.max(v)),
    }


def summarize(frame: Any) -> dict[str, Any]:
    """Per method: detection by fault kind and observability class, delays,
    false alarms per healthy wheel-hour, persistence (clears while active,
    re-flags), smallest detectable sizes, cause accuracy and the ROC."""
    summary: dict[str, Any] = {"runs": int(frame["run"].nunique()), "methods": {}}
    for method, g in frame.groupby("method", sort=True):
        faults = [f for s in g["faults"] for f in json.loads(s)]
        hours = float(g["healthy_hours"].sum())
        per_kind: dict[str, Any] = {}
        for kind in sorted({f["kind"] for f in faults}) + ["all"]:
            fs = [f for f in faults if kind in ("all", f["kind"])]
            detected = [f for f in fs if f["delay"] is not None]
            entry = _detection(fs)
            if names_causes(method):
                entry.update(_diagnosis(detected))
            per_kind[kind] = entry
        persistent = [f for f in faults if f.get("persistent")]
        iso = g["isolation_accuracy"].dropna()
        false_alarms = int(g["false_alarms"].sum())
        flown = [f for f in faults if "pointing_rms_deg_with_fdir" in f]
        if flown:
            with_ = np.array([f["pointing_rms_deg_with_fdir"] for f in flown])
            without = np.array([f["pointing_rms_deg_without_fdir"] for f in flown])
            summary.setdefault(
                "fdir",
                {
                    "faults": len(flown),
                    "rms_error_deg_with": _quantiles(with_),
                    "rms_error_deg_without": _quantiles(without),
                    "peak_error_deg_with": _quantiles(
                        np.array([f["pointing_peak_deg_with_fdir"] for f in flown])
                    ),
                    "peak_error_deg_without": _quantiles(
                        np.array([f["pointing_peak_deg_without_fdir"] for f in flown])
                    ),
                    "better_with_share": float(np.mean(with_ < without)),
                    "worse_with_share": float(np.mean(with_ > 1.1 * without)),
                },
            )
        summary["methods"][method] = {
            "false_alarms": false_alarms,
            "healthy_hours": hours,
            "false_alarms_per_hour": false_alarms / hours if hours > 0 else None,
            "isolation_accuracy": float(iso.mean()) if len(iso) else None,
            "cpu_s_per_run": float(g["cpu_s"].mean()),
            "ekf_steps_per_run": float(g["ekf_steps"].mean()),
            "by_kind": per_kind,
            "by_observability": {
                c: _detection([f for f in faults if f.get("observability_class") == c])
                for c in ("observable", "marginal", "unobservable")
            },
            # the same classes by the score without the stiction allowance
            "by_observability_literal": {
                c: _detection([f for f in faults if f.get("observability_literal_class") == c])
                for c in ("observable", "marginal", "unobservable")
            },
            # observable faults on a wheel that does not spend most of the
            # fault resting under a command friction could hold
            "observable_moving": _detection(
                [
                    f
                    for f in faults
                    if f.get("observability_class") == "observable"
                    and f.get("rest_share", 0.0) < 0.5
                ]
            ),
            "persistent": {
                "faults": len(persistent),
                "detected": sum(1 for f in persistent if f["delay"] is not None),
                "clears_while_active": sum(f["clears_while_active"] for f in persistent),
                "reflags": sum(f["reflags"] for f in persistent),
            },
            "min_detectable": {k: min_detectable(faults, k) for k in _SEVERITY},
            "ended": _ended([f for f in faults if not f.get("persistent")]),
        }
        if names_causes(method):
            observable = [
                f
                for f in faults
                if f.get("observability_class") == "observable" and f["delay"] is not None
            ]
            summary["methods"][method]["by_observability"]["observable"].update(
                _diagnosis(observable)
            )
        rocs = [json.loads(s) for s in g["roc"]]
        if any(rocs):
            roc: dict[float, dict[str, float]] = {}
            total_faults = len(faults)
            for points in rocs:
                for p in points:
                    e = roc.setdefault(
                        p["false_alarm_rate_setting"], {"detected": 0, "false_alarms": 0}
                    )
                    e["detected"] += p["detected"]
                    e["false_alarms"] += p["false_alarms"]
            summary["methods"][method]["roc"] = [
                {
                    "false_alarm_rate_setting": a,
                    "detection_rate": v["detected"] / total_faults if total_faults else None,
                    "false_alarms_per_hour": v["false_alarms"] / hours if hours > 0 else None,
                }
                for a, v in sorted(roc.items(), reverse=True)
            ]
    return summary


def write_outputs(frame: Any, out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.png`` beside ``runs.parquet``."""
    from ..outputs import OutputSet
    from ..plots import plot_summary

    summary = summarize(frame)
    with OutputSet(out, ("summary.json", "summary.png")) as f:
        f.path("summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
        plot_summary(frame, summary, f.path("summary.png"))
        f.commit()
    return summary
