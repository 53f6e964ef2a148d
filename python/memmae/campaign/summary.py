"""``summary.json``: detection, false alarms, causes and the ROC, per
method and fault kind, from the ``runs`` table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..estimators import names_causes

__all__ = ["summarize", "write_outputs"]


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarize(frame: Any) -> dict[str, Any]:
    """Per method and fault kind: detection rate, median and 95th-percentile
    delay, false alarms per hour, isolation accuracy, cause accuracy."""
    summary: dict[str, Any] = {"runs": int(frame["run"].nunique()), "methods": {}}
    for method, g in frame.groupby("method", sort=True):
        faults = [f for s in g["faults"] for f in json.loads(s)]
        hours = float(g["healthy_hours"].sum())
        per_kind: dict[str, Any] = {}
        for kind in sorted({f["kind"] for f in faults}) + ["all"]:
            fs = [f for f in faults if kind in ("all", f["kind"])]
            delays = [f["delay"] for f in fs if f["delay"] is not None]
            detected = [f for f in fs if f["delay"] is not None]
            entry = {
                "faults": len(fs),
                "detection_rate": len(detected) / len(fs) if fs else None,
                "median_delay": _percentile(delays, 50),
                "p95_delay": _percentile(delays, 95),
            }
            if names_causes(method):
                correct = [f for f in detected if f["cause_decided"] == f["cause_true"]]
                entry["cause_accuracy"] = len(correct) / len(detected) if detected else None
                entry["cause_ambiguous"] = (
                    sum(1 for f in detected if f["cause_decided"] and "|" in f["cause_decided"])
                    / len(detected)
                    if detected
                    else None
                )
            per_kind[kind] = entry
        iso = g["isolation_accuracy"].dropna()
        summary["methods"][method] = {
            "false_alarms": int(g["false_alarms"].sum()),
            "healthy_hours": hours,
            "false_alarms_per_hour": float(g["false_alarms"].sum()) / hours if hours > 0 else None,
            "isolation_accuracy": float(iso.mean()) if len(iso) else None,
            "cpu_s_per_run": float(g["cpu_s"].mean()),
            "ekf_steps_per_run": float(g["ekf_steps"].mean()),
            "by_kind": per_kind,
        }
        rocs = [json.loads(s) for s in g["roc"]]
        if any(rocs):
            roc: dict[float, dict[str, float]] = {}
            total_faults = len(faults)
            for points in rocs:
                for p in points:
                    e = roc.setdefault(p["false_alarm"], {"detected": 0, "false_alarms": 0})
                    e["detected"] += p["detected"]
                    e["false_alarms"] += p["false_alarms"]
            summary["methods"][method]["roc"] = [
                {
                    "false_alarm": a,
                    "detection_rate": v["detected"] / total_faults if total_faults else None,
                    "false_alarms_per_hour": v["false_alarms"] / hours if hours > 0 else None,
                }
                for a, v in sorted(roc.items(), reverse=True)
            ]
    return summary


def write_outputs(frame: Any, out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.png`` beside ``runs.parquet``."""
    from ..plots import plot_summary

    summary = summarize(frame)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    plot_summary(frame, summary, out / "summary.png")
    return summary
