"""``summary.json``: detection, false alarms, causes and the ROC, per
method and fault kind, from the ``runs`` table.

The summary is accumulated batch by batch (:class:`Summary`), so a
campaign's ``runs.parquet`` is read in slices and never held whole: what
is kept is a few numbers per fault and per run (about 1.4 MB per 1000
runs, measured), not the table's JSON.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..estimators import names_causes
from ..metrics import CLEAR_WINDOW_S

__all__ = ["Summary", "summarize", "summarize_file", "write_outputs", "write_outputs_from"]


def _percentile(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if len(values) else None


#: Per kind, how a fault's size grows with its magnitude (so "smallest size
#: detected" reads in the scenario's own units: gain the factor alpha on K,
#: the largest alpha; the others the magnitude's absolute value).
_SEVERITY = {
    "gain": lambda m: 1.0 - m,
    "bias": np.abs,
    "viscous": np.abs,
    "coulomb": np.abs,
}

#: A detected fault flagged more than this after its allowance ideal delay
#: counts in ``late_after_allowance_ideal`` (s).
ALLOWANCE_IDEAL_SLACK_S = 1.0

#: Detection probability at which the smallest detectable size is read.
MIN_DETECTABLE_PROBABILITY = 0.9

#: Per-fault numbers kept (``None`` and absent keys as NaN).
_FLOATS = (
    "delay",
    "ideal_delay",
    "allowance_ideal_delay",
    "magnitude",
    "rest_share",
    "clear_delay",
    "decide_time",
    "size_error",
    "pointing_rms_deg_with_fdir",
    "pointing_rms_deg_without_fdir",
    "pointing_peak_deg_with_fdir",
    "pointing_peak_deg_without_fdir",
)
#: Per-fault flags kept as 1 (true), 0 (false) or -1 (``None``, absent).
_FLAGS = ("persistent", "flagged_at_end", "excited_after_end", "within_2_sigma", "cause_correct")
#: Per-fault counts.
_COUNTS = ("clears_while_active", "reflags")
#: Per-fault labels, kept as codes into a table of the labels seen.
_LABELS = (
    "kind",
    "observability_class",
    "observability_literal_class",
    "cause_true",
    "cause_decided",
)


#: Each kept number's array type.
_TYPES: dict[str, Any] = {
    **dict.fromkeys(_FLOATS, np.float64),
    **dict.fromkeys(_FLAGS, np.int8),
    **dict.fromkeys(_COUNTS, np.int64),
    **dict.fromkeys(_LABELS, np.int32),
}


def _flag(v: Any) -> int:
    return -1 if v is None else int(bool(v))


class _Faults:
    """One method's faults as columns, grown batch by batch."""

    def __init__(self) -> None:
        self._parts: list[dict[str, np.ndarray]] = []
        self.labels: list[str | None] = [None]
        self._code: dict[str | None, int] = {None: 0}
        self.columns: dict[str, np.ndarray] = {}

    def add(self, faults: list[dict[str, Any]]) -> None:
        if not faults:
            return
        part: dict[str, np.ndarray] = {}
        for k in _FLOATS:
            part[k] = np.array([np.nan if f.get(k) is None else f[k] for f in faults], _TYPES[k])
        for k in _FLAGS:
            if k == "cause_correct":
                # runs.parquet of older versions: the decided cause against the true one
                values = [f.get(k, f.get("cause_decided") == f.get("cause_true")) for f in faults]
            else:
                values = [f.get(k) for f in faults]
            part[k] = np.array([_flag(v) for v in values], _TYPES[k])
        for k in _COUNTS:
            part[k] = np.array([f.get(k, 0) for f in faults], _TYPES[k])
        for k in _LABELS:
            part[k] = np.array([self._label(f.get(k)) for f in faults], _TYPES[k])
        self._parts.append(part)

    def _label(self, v: str | None) -> int:
        code = self._code.get(v)
        if code is None:
            code = self._code[v] = len(self.labels)
            self.labels.append(v)
        return code

    def finish(self) -> None:
        self.columns = {
            k: np.concatenate([p[k] for p in self._parts]) if self._parts else np.zeros(0, t)
            for k, t in _TYPES.items()
        }
        self._parts = []

    def __len__(self) -> int:
        return len(self.columns["delay"])

    def where(self, key: str, label: str | None) -> np.ndarray:
        """The faults whose ``key`` is ``label``."""
        code = self._code.get(label)
        return self.columns[key] == code if code is not None else np.zeros(len(self), bool)

    def label_values(self, key: str) -> list[str | None]:
        """The labels of ``key``, fault by fault."""
        return [self.labels[c] for c in self.columns[key]]


def _detection(f: _Faults, sel: np.ndarray) -> dict[str, Any]:
    delay = f.columns["delay"]
    found = sel & ~np.isnan(delay)
    # the ideal step 1's delays on the faults this method detected (the
    # same faults as its own delays; runs.parquet of older versions lack them)
    ideal = f.columns["ideal_delay"][found]
    ideal = ideal[~np.isnan(ideal)]
    allowed = f.columns["allowance_ideal_delay"][found]
    late = int(np.sum(delay[found] > allowed + ALLOWANCE_IDEAL_SLACK_S))  # NaN: not late
    allowed = allowed[~np.isnan(allowed)]
    n = int(sel.sum())
    return {
        "faults": n,
        "detection_rate": int(found.sum()) / n if n else None,
        "median_delay": _percentile(delay[found], 50),
        "p95_delay": _percentile(delay[found], 95),
        "ideal_median_delay": _percentile(ideal, 50),
        "ideal_p95_delay": _percentile(ideal, 95),
        "allowance_ideal_median_delay": _percentile(allowed, 50),
        "allowance_ideal_p95_delay": _percentile(allowed, 95),
        "late_after_allowance_ideal": late,
    }


def min_detectable(f: _Faults, kind: str) -> float | None:
    """The smallest size ``s`` (in the magnitude's units) such that faults of
    ``kind`` at least as severe as ``s`` are detected at a rate of at least
    0.9; ``None`` if no such size (or no faults)."""
    sel = f.where("kind", kind)
    magnitude = f.columns["magnitude"][sel]
    detected = ~np.isnan(f.columns["delay"][sel])
    order = np.argsort(-_SEVERITY[kind](magnitude), kind="stable")
    rate = np.cumsum(detected[order]) / np.arange(1, len(order) + 1)
    ok = np.flatnonzero(rate >= MIN_DETECTABLE_PROBABILITY)
    if not len(ok):
        return None
    best = float(magnitude[order][ok[-1]])
    return best if kind == "gain" else abs(best)


def _ended(f: _Faults, sel: np.ndarray) -> dict[str, Any]:
    """Faults that end: how many were still flagged at their end, how many
    of those cleared (within 3 s), and how soon after the end; and the same
    for those whose wheel was excited after the end (the fault, had it gone
    on for 3 s, would have been observable), where a clear is due."""
    c = f.columns
    delay = c["clear_delay"]
    cleared = sel & ~np.isnan(delay)
    at_end = sel & (c["flagged_at_end"] == 1)
    excited = at_end & (c["excited_after_end"] == 1)
    return {
        "faults": int(sel.sum()),
        "flagged_at_end": int(at_end.sum()),
        "cleared": int(cleared.sum()),
        "cleared_within_3s": int((delay[cleared] <= CLEAR_WINDOW_S).sum()),
        "median_clear_delay": _percentile(delay[cleared], 50),
        "p95_clear_delay": _percentile(delay[cleared], 95),
        "flagged_at_end_excited": int(excited.sum()),
        "excited_cleared_within_3s": int(
            (excited & ~np.isnan(delay) & (delay <= CLEAR_WINDOW_S)).sum()
        ),
    }


def _diagnosis(f: _Faults, sel: np.ndarray) -> dict[str, Any]:
    """Step 2 on detected faults: cause accuracy (the metrics docs: the true cause, or
    an unseparated pair holding it), the share decided as a set, time from
    the flag to the final decision, size error median and p95 (the metrics docs), and
    the share of sized decisions whose truth is within two stated sigmas."""
    c = f.columns
    n = int(sel.sum())
    times = c["decide_time"][sel]
    errors = c["size_error"][sel]
    within = c["within_2_sigma"][sel]
    within = within[within >= 0]
    ambiguous = np.array([v is not None and "|" in v for v in f.labels])
    return {
        "cause_accuracy": int((c["cause_correct"][sel] == 1).sum()) / n if n else None,
        "cause_ambiguous": int(ambiguous[c["cause_decided"][sel]].sum()) / n if n else None,
        "decide_time_median": _percentile(times[~np.isnan(times)], 50),
        "size_error_median": _percentile(errors[~np.isnan(errors)], 50),
        "size_error_p95": _percentile(errors[~np.isnan(errors)], 95),
        "sigma_coverage": int(within.sum()) / len(within) if len(within) else None,
    }


def _quantiles(v: Any) -> dict[str, float]:
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(np.max(v)),
    }


#: Columns of ``runs.parquet`` the summary reads.
COLUMNS = (
    "run",
    "method",
    "faults",
    "roc",
    "healthy_hours",
    "false_alarms",
    "isolation_accuracy",
    "cpu_s",
    "ekf_steps",
)


class _Method:
    """What the summary keeps of one method's rows."""

    def __init__(self) -> None:
        self.faults = _Faults()
        self.rows: dict[str, list[np.ndarray]] = {
            k: []
            for k in ("healthy_hours", "false_alarms", "isolation_accuracy", "cpu_s", "ekf_steps")
        }
        self.roc: dict[float, dict[str, int]] = {}
        self.any_roc = False


class Summary:
    """The campaign summary, accumulated from batches of ``runs`` rows in
    table order (:meth:`add`); :meth:`result` is ``summary.json``."""

    def __init__(self) -> None:
        self._methods: dict[str, _Method] = {}
        self._runs: list[np.ndarray] = []
        self._done = False

    def add(self, rows: Any) -> None:
        """One batch: a DataFrame with the :data:`COLUMNS` of ``runs``."""
        self._runs.append(np.unique(np.asarray(rows["run"])))
        for method, g in rows.groupby("method", sort=False):
            m = self._methods.setdefault(str(method), _Method())
            m.faults.add([f for s in g["faults"] for f in json.loads(s)])
            for k, col in m.rows.items():
                col.append(g[k].to_numpy(dtype=float))
            for s in g["roc"]:
                points = json.loads(s)
                m.any_roc = m.any_roc or bool(points)
                for p in points:
                    e = m.roc.setdefault(
                        p["false_alarm_rate_setting"], {"detected": 0, "false_alarms": 0}
                    )
                    e["detected"] += p["detected"]
                    e["false_alarms"] += p["false_alarms"]

    def faults(self) -> dict[str, _Faults]:
        """Each method's faults (after :meth:`result`)."""
        return {k: v.faults for k, v in sorted(self._methods.items())}

    def result(self) -> dict[str, Any]:
        """Per method: detection by fault kind and observability class, delays,
        false alarms per healthy wheel-hour, persistence (clears while active,
        re-flags), smallest detectable sizes, cause accuracy and the ROC."""
        runs = np.unique(np.concatenate(self._runs)) if self._runs else np.zeros(0)
        summary: dict[str, Any] = {"runs": len(runs), "methods": {}}
        for method, m in sorted(self._methods.items()):
            if not self._done:
                m.faults.finish()
            summary["methods"][method] = self._method(method, m, summary)
        self._done = True
        return summary

    @staticmethod
    def _method(method: str, m: _Method, summary: dict[str, Any]) -> dict[str, Any]:
        import pandas as pd

        f = m.faults
        c = f.columns
        rows = {k: np.concatenate(v) if v else np.zeros(0) for k, v in m.rows.items()}
        every = np.ones(len(f), bool)
        detected = ~np.isnan(c["delay"])
        per_kind: dict[str, Any] = {}
        kinds = sorted({k for k in f.label_values("kind") if k is not None})
        for kind in [*kinds, "all"]:
            sel = every if kind == "all" else f.where("kind", kind)
            entry = _detection(f, sel)
            if names_causes(method):
                entry.update(_diagnosis(f, sel & detected))
            per_kind[kind] = entry
        persistent = c["persistent"] == 1
        hours = float(pd.Series(rows["healthy_hours"]).sum())
        iso = pd.Series(rows["isolation_accuracy"]).dropna()
        false_alarms = int(rows["false_alarms"].sum())
        with_ = c["pointing_rms_deg_with_fdir"]
        flown = ~np.isnan(with_)
        if flown.any():
            without = c["pointing_rms_deg_without_fdir"][flown]
            summary.setdefault(
                "fdir",
                {
                    "faults": int(flown.sum()),
                    "rms_error_deg_with": _quantiles(with_[flown]),
                    "rms_error_deg_without": _quantiles(without),
                    "peak_error_deg_with": _quantiles(c["pointing_peak_deg_with_fdir"][flown]),
                    "peak_error_deg_without": _quantiles(
                        c["pointing_peak_deg_without_fdir"][flown]
                    ),
                    "better_with_share": float(np.mean(with_[flown] < without)),
                    "worse_with_share": float(np.mean(with_[flown] > 1.1 * without)),
                },
            )
        observable = f.where("observability_class", "observable")
        rest = np.nan_to_num(c["rest_share"], nan=0.0)
        out: dict[str, Any] = {
            "false_alarms": false_alarms,
            "healthy_hours": hours,
            "false_alarms_per_hour": false_alarms / hours if hours > 0 else None,
            "isolation_accuracy": float(iso.mean()) if len(iso) else None,
            "cpu_s_per_run": float(pd.Series(rows["cpu_s"]).mean()),
            "ekf_steps_per_run": float(pd.Series(rows["ekf_steps"]).mean()),
            "by_kind": per_kind,
            "by_observability": {
                k: _detection(f, f.where("observability_class", k))
                for k in ("observable", "marginal", "unobservable")
            },
            # the same classes by the score without the stiction allowance
            "by_observability_literal": {
                k: _detection(f, f.where("observability_literal_class", k))
                for k in ("observable", "marginal", "unobservable")
            },
            # observable faults on a wheel that does not spend most of the
            # fault resting under a command friction could hold
            "observable_moving": _detection(f, observable & (rest < 0.5)),
            "persistent": {
                "faults": int(persistent.sum()),
                "detected": int((persistent & detected).sum()),
                "clears_while_active": int(c["clears_while_active"][persistent].sum()),
                "reflags": int(c["reflags"][persistent].sum()),
            },
            "min_detectable": {k: min_detectable(f, k) for k in _SEVERITY},
            "ended": _ended(f, c["persistent"] != 1),
        }
        if names_causes(method):
            out["by_observability"]["observable"].update(_diagnosis(f, observable & detected))
        if m.any_roc:
            total = len(f)
            out["roc"] = [
                {
                    "false_alarm_rate_setting": a,
                    "detection_rate": v["detected"] / total if total else None,
                    "false_alarms_per_hour": v["false_alarms"] / hours if hours > 0 else None,
                }
                for a, v in sorted(m.roc.items(), reverse=True)
            ]
        return out


def summarize(frame: Any) -> dict[str, Any]:
    """``summary.json`` of a ``runs`` table held in memory (see :class:`Summary`)."""
    s = Summary()
    s.add(frame)
    return s.result()


#: Rows of ``runs.parquet`` read at a time.
BATCH_ROWS = 5_000


def _batches(path: Path) -> Iterator[Any]:
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as f:
        for b in f.iter_batches(batch_size=BATCH_ROWS, columns=list(COLUMNS)):
            yield b.to_pandas()


def _accumulate(batches: Iterable[Any]) -> Summary:
    s = Summary()
    for b in batches:
        s.add(b)
    return s


def summarize_file(path: Path) -> dict[str, Any]:
    """``summary.json`` of a ``runs.parquet``, read in slices of :data:`BATCH_ROWS` rows."""
    return _accumulate(_batches(path)).result()


def _write(s: Summary, out: Path) -> dict[str, Any]:
    from ..outputs import OutputSet
    from ..plots import plot_summary

    summary = s.result()
    with OutputSet(out, ("summary.json", "summary.png")) as f:
        f.path("summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
        plot_summary(s.faults(), summary, f.path("summary.png"))
        f.commit()
    return summary


def write_outputs(frame: Any, out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.png`` beside ``runs.parquet``, from the
    table in memory."""
    s = Summary()
    s.add(frame)
    return _write(s, out)


def write_outputs_from(out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.png`` from ``out/runs.parquet``, read
    in slices (the table is never held whole)."""
    return _write(_accumulate(_batches(Path(out) / "runs.parquet")), out)
