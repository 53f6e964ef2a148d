"""Diagnosing recorded telemetry: events, per-sample status, a JSON record,
a figure and a human summary (``memmae diagnose``).

Works on any telemetry in memmae's format (or mapped to it with a
:class:`~memmae.columns.ColumnMap`) with the spacecraft configuration that
flew it; nothing about the truth is used.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .columns import ColumnMap
from .config import SpacecraftConfig
from .errors import MemmaeError
from .estimators import CAUSE_UNITS, make_estimator
from .outputs import OutputSet
from .telemetry import (
    CHUNK_ROWS,
    Telemetry,
    TelemetrySource,
    check_sample_time,
    csv_times,
    iter_telemetry,
    read_telemetry,
)

__all__ = ["Diagnosis", "StreamingDiagnoser", "describe_size", "diagnose", "diagnose_file"]

#: The files of ``memmae diagnose``.
OUTPUT_NAMES = ("events.csv", "status.csv", "diagnosis.json", "report.png")
#: Rows of a long file kept for the figure (between this and twice it).
PLOT_POINTS = 20_000

EVENT_COLUMNS = ["t", "wheel", "event", "cause", "probability", "estimate", "estimate_std"]
#: ``rwI_state`` in ``status.csv``, by the estimators' state code.
WHEEL_STATES = ("healthy", "flagged", "held")


def describe_size(cause: str, estimate: float, std: float | None, nominal_k: float) -> str:
    """A decided cause's size for people: ``K ratio 0.41 +- 0.03`` (and
    "dead" near 0), else the estimate and its standard deviation in SI."""
    if cause == "K":
        ratio = estimate / nominal_k
        text = f"K ratio {ratio:.2f}"
        if std is not None:
            text += f" +- {std / nominal_k:.2f}"
        return text + (" -> dead (no response)" if abs(ratio) < 0.1 else "")
    text = f"{cause} estimate {estimate:.3g}"
    if std is not None:
        text += f" +- {std:.2g}"
    return f"{text} {CAUSE_UNITS[cause]}"


@dataclass
class Diagnosis:
    """What :func:`diagnose` found."""

    method: str
    events: list[tuple[float, int, str, str | None, float | None, float | None, float | None]]
    status: Any  # pandas.DataFrame
    result: dict[str, Any]
    telemetry: Telemetry
    skipped: int
    #: Each wheel's configured motor constant, N m/A (for K ratios).
    nominal_k: tuple[float, ...] = ()
    #: What the estimator's measurement screen rejected (``screen_counts``).
    screen: dict[str, int] = field(default_factory=dict)
    #: Rows of the telemetry (``status`` and ``telemetry`` hold every
    #: ``stride``-th row after :func:`diagnose_file`).
    total_rows: int | None = None
    stride: int = 1

    @property
    def rows(self) -> int:
        """Samples in the telemetry."""
        return self.total_rows if self.total_rows is not None else len(self.telemetry)

    @property
    def gaps(self) -> int:
        """Gaps in the time column."""
        return self.telemetry.gaps

    @property
    def missing_samples(self) -> int:
        """Samples missing in the gaps."""
        return self.telemetry.missing_samples

    @property
    def nan_rows(self) -> int:
        """Rows with a NaN measurement or command."""
        return self.telemetry.nan_rows

    def events_frame(self) -> Any:
        """``events.csv`` as a DataFrame."""
        import pandas as pd

        frame = pd.DataFrame(self.events, columns=EVENT_COLUMNS)
        frame["t"] = csv_times(frame["t"])
        return frame

    def to_dict(self) -> dict[str, Any]:
        """``diagnosis.json``: what was read, what the screen rejected, every
        event at full precision and the summary lines (JSON ``null`` where a
        value does not apply)."""
        from . import __version__

        def num(v: Any) -> Any:
            return None if v is None or not np.isfinite(v) else float(v)

        tel = self.telemetry
        return {
            "memmae_version": __version__,
            "method": self.method,
            "telemetry": {
                "source": tel.source,
                "rows": self.rows,
                "wheels": tel.wheel_count,
                "dt": tel.dt,
                "epoch": tel.epoch,
                "gaps": self.gaps,
                "missing_samples": self.missing_samples,
                "nan_rows": self.nan_rows,
            },
            "skipped_samples": self.skipped,
            "screen": dict(self.screen),
            "events": [
                {
                    "t": float(t),
                    "wheel": int(w),
                    "event": ev,
                    "cause": cause,
                    "probability": num(p),
                    "estimate": num(est),
                    "estimate_std": num(std),
                }
                for t, w, ev, cause, p, est, std in self.events
            ],
            "summary": self.summary(),
        }

    def write_json(self, path: str | Path) -> None:
        """Writes :meth:`to_dict` as JSON."""
        import json

        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        Path(path).write_text(text + "\n", encoding="utf-8")

    def summary(self) -> list[str]:
        """One line per wheel event, for people."""
        lines = []
        for t, wheel, event, cause, p, est, std in self.events:
            if event == "flagged":
                lines.append(f"RW{wheel} flagged at {t:.2f} s")
            elif event == "cleared":
                why = f": healthy under excitation that would show {cause}" if cause else ""
                lines.append(f"RW{wheel} cleared at {t:.2f} s{why}")
            elif event == "held":
                lines.append(
                    f"RW{wheel} held at {t:.2f} s: the fault no longer shows; "
                    f"still flagged until the data rule out {cause}"
                )
            elif event == "resumed":
                lines.append(f"RW{wheel} fault shows again at {t:.2f} s")
            elif event == "final":
                text = f"RW{wheel} episode ended at {t:.2f} s, final diagnosis: {cause} (p={p:.2f})"
                if est is not None and cause in CAUSE_UNITS:
                    text += ", " + describe_size(cause, est, std, self.nominal_k[wheel - 1])
                lines.append(text)
            elif cause == "none":
                lines.append(f"RW{wheel} at {t:.2f} s: no fault after all (p={p:.2f})")
            else:
                text = f"RW{wheel} at {t:.2f} s: cause {cause} (p={p:.2f})"
                if est is not None and cause in CAUSE_UNITS:
                    text += ", " + describe_size(cause, est, std, self.nominal_k[wheel - 1])
                lines.append(text)
        if not lines:
            lines.append("no wheel flagged")
        tel = self.telemetry
        lines.append(
            f"{self.rows} samples at dt = {tel.dt:g} s, {self.gaps} gaps "
            f"({self.missing_samples} samples missing), {self.nan_rows} rows with NaN; "
            f"{self.skipped} samples skipped by the {self.method} estimator"
        )
        c = self.screen
        if c.get("rejected_samples") or c.get("restarts"):
            lines.append(
                f"screen: {c['rejected_samples']} samples rejected ({c['out_of_range']} values "
                f"out of range, {c['jumps']} jumps, {c['stuck']} stuck), "
                f"{c['restarts']} restarts after gaps"
            )
        return lines

    def write(self, out: str | Path, inputs: tuple[Path | None, ...] = ()) -> list[Path]:
        """``events.csv``, ``status.csv``, ``diagnosis.json`` and
        ``report.png`` into ``out``, all or none (see :mod:`memmae.outputs`);
        ``inputs`` are paths the outputs must not overwrite."""
        from .plots import plot_diagnosis

        with OutputSet(out, OUTPUT_NAMES, inputs) as files:
            self.events_frame().to_csv(files.path("events.csv"), index=False)
            self.status.to_csv(files.path("status.csv"), index=False)
            self.write_json(files.path("diagnosis.json"))
            plot_diagnosis(self, files.path("report.png"))
            return files.commit()


def _status(tel: Telemetry, r: dict[str, Any]) -> Any:
    """``status.csv`` rows for one run of the estimator."""
    import pandas as pd

    n = tel.wheel_count
    cols: dict[str, Any] = {"t": csv_times(tel.t), "mode": r["mode"]}
    for i in range(n):
        cols[f"rw{i + 1}_flagged"] = r["flagged"][:, i].astype(np.int8)
    states = np.array(WHEEL_STATES)
    for i in range(n):
        cols[f"rw{i + 1}_state"] = states[r["state"][:, i]]
    for key in ("statistic", "threshold", "estimate", "estimate_std"):
        for i in range(n):
            cols[f"rw{i + 1}_{key}"] = r[key][:, i]
    for name in ("skipped", "rejected", "restarted"):
        cols[name] = r[name].astype(np.int8)
    return pd.DataFrame(cols)


def _run(est: Any, tel: Telemetry) -> dict[str, Any]:
    try:
        return est.run(tel.t, tel.gyro, tel.wheel_speed, tel.cmd, first_row=tel.first_row)
    except MemmaeError as e:
        raise type(e)(f"{tel.source}: {e}" if tel.source else str(e)) from None


def diagnose(
    telemetry: Telemetry | TelemetrySource,
    config: SpacecraftConfig | str | Path,
    method: str = "memmae",
    *,
    columns: ColumnMap | str | Path | None = None,
    **options: Any,
) -> Diagnosis:
    """Diagnoses telemetry in memory (for a file of any size, in bounded
    memory, use :func:`diagnose_file`).

    Args:
        telemetry: a :class:`~memmae.telemetry.Telemetry`, a ``.csv`` or
            ``.parquet`` path, a pandas DataFrame, or arrays ``(t, gyro,
            wheel_speed, cmd)`` in s, rad/s, rad/s and N m (see
            :func:`~memmae.telemetry.read_telemetry`). Its sample time must be
            the configuration's ``sensors.dt``.
        config: the spacecraft: a :class:`~memmae.config.SpacecraftConfig`,
            a preset name (``reference``, ``pyramid4``) or a TOML path.
        method: ``memmae``, ``emmae`` (one EKF per single-wheel dead
            hypothesis) or ``emmae-full`` (EMMAE with every cause).
        columns: a column and unit mapping (or its TOML path) for
            telemetry that is not in memmae's names and SI units.
        **options: estimator tuning by name (``false_alarm_rate`` in false
            alarms per wheel-hour, ...; see ``memmae.estimators.OPTIONS``).

    Returns:
        The :class:`Diagnosis`: events, per-sample status and arrays.
    """
    config = SpacecraftConfig.resolve(config)
    tel = read_telemetry(telemetry, config.wheel_count, columns=columns)
    _check_dt(tel, config)
    est = make_estimator(config, method, **options)
    r = _run(est, tel)
    events = [tuple(e) for e in r["events"]]
    k0 = tuple(w.motor_constant for w in config.wheels)
    return Diagnosis(
        method,
        events,
        _status(tel, r),
        r,
        tel,
        int(est.skipped),
        k0,
        screen=dict(est.screen_counts),
    )


def _check_dt(tel: Telemetry, config: SpacecraftConfig) -> None:
    if len(tel) > 1:
        check_sample_time(
            tel.dt, config.sensors.dt, tel.source or "telemetry", tel.epoch is not None
        )


class _Decimated:
    """Every ``stride``-th row of a long run, the stride doubling whenever
    more than ``2 * points`` rows are kept (for the figure)."""

    def __init__(self, points: int) -> None:
        self.points = points
        self.stride = 1
        self.parts: list[tuple[np.ndarray, Any, Telemetry, np.ndarray]] = []
        self.kept = 0

    def add(self, first: int, tel: Telemetry, status: Any, probs: np.ndarray) -> None:
        idx = np.arange(first, first + len(tel))
        keep = np.flatnonzero(idx % self.stride == 0)
        self.parts.append((idx[keep], status.iloc[keep], _take(tel, keep), probs[keep]))
        self.kept += len(keep)
        while self.kept > 2 * self.points:
            self.stride *= 2
            parts = []
            for i, st, t, p in self.parts:
                k = np.flatnonzero(i % self.stride == 0)
                parts.append((i[k], st.iloc[k], _take(t, k), p[k]))
            self.parts = parts
            self.kept = sum(len(i) for i, *_ in parts)


def _take(tel: Telemetry, rows: np.ndarray) -> Telemetry:
    return replace(
        tel,
        t=tel.t[rows],
        gyro=tel.gyro[rows],
        wheel_speed=tel.wheel_speed[rows],
        cmd=tel.cmd[rows],
        attitude=None if tel.attitude is None else tel.attitude[rows],
    )


def diagnose_file(
    path: str | Path,
    config: SpacecraftConfig | str | Path,
    out: str | Path,
    method: str = "memmae",
    *,
    columns: ColumnMap | str | Path | None = None,
    inputs: tuple[Path | None, ...] = (),
    chunk_rows: int = CHUNK_ROWS,
    plot_points: int = PLOT_POINTS,
    **options: Any,
) -> Diagnosis:
    """Diagnoses a telemetry file of any size in bounded memory and writes
    ``events.csv``, ``status.csv`` (every row), ``diagnosis.json`` and
    ``report.png`` (at most about ``2 * plot_points`` rows) into ``out``,
    all or none.

    The file is read in chunks of ``chunk_rows`` rows; the results equal
    :func:`diagnose` on the whole file. ``config``, ``method``, ``columns``
    and ``options`` are as in :func:`diagnose`; ``inputs`` are paths the
    outputs must not overwrite (the telemetry is always one). Returns the
    diagnosis with the figure's rows in ``status`` and ``telemetry``."""
    import pandas as pd

    from .plots import plot_diagnosis

    config = SpacecraftConfig.resolve(config)
    cmap = ColumnMap.load(columns) if isinstance(columns, (str, Path)) else columns
    est = make_estimator(config, method, **options)
    src = Path(path)
    keep = _Decimated(plot_points)
    events: list[tuple] = []
    counts = {"rows": 0, "gaps": 0, "missing": 0, "nan": 0}
    first: Telemetry | None = None
    with OutputSet(out, OUTPUT_NAMES, (src, *inputs)) as files:
        status_path = files.path("status.csv")
        chunks = iter_telemetry(
            src, config.wheel_count, config.sensors.dt, chunk_rows, columns=cmap
        )
        for tel in chunks:
            first = first or tel
            r = _run(est, tel)
            status = _status(tel, r)
            status.to_csv(status_path, mode="a", header=counts["rows"] == 0, index=False)
            events.extend(tuple(e) for e in r["events"])
            keep.add(counts["rows"], tel, status, r["probabilities"])
            counts["rows"] += len(tel)
            counts["gaps"] += tel.gaps
            counts["missing"] += tel.missing_samples
            counts["nan"] += tel.nan_rows
        assert first is not None  # iter_telemetry raises on a file without rows
        parts = keep.parts
        tel = replace(
            first,
            t=np.concatenate([p[2].t for p in parts]),
            gyro=np.concatenate([p[2].gyro for p in parts]),
            wheel_speed=np.concatenate([p[2].wheel_speed for p in parts]),
            cmd=np.concatenate([p[2].cmd for p in parts]),
            attitude=None,
            gaps=counts["gaps"],
            missing_samples=counts["missing"],
            nan_rows=counts["nan"],
        )
        diag = Diagnosis(
            method,
            events,
            pd.concat([p[1] for p in parts], ignore_index=True),
            {"probabilities": np.concatenate([p[3] for p in parts])},
            tel,
            int(est.skipped),
            tuple(w.motor_constant for w in config.wheels),
            screen=dict(est.screen_counts),
            total_rows=counts["rows"],
            stride=keep.stride,
        )
        diag.events_frame().to_csv(files.path("events.csv"), index=False)
        diag.write_json(files.path("diagnosis.json"))
        plot_diagnosis(diag, files.path("report.png"))
        files.commit()
    return diag


class StreamingDiagnoser:
    """Feed telemetry rows as they arrive (onboard-like use).

    ``feed(t, gyro, wheel_speeds, wheel_cmds)`` returns the step result of
    the underlying ``Memmae`` (or ``Emmae``); events accumulate in
    :attr:`events` exactly as :func:`diagnose` writes them.
    """

    def __init__(
        self, config: SpacecraftConfig | str | Path, method: str = "memmae", **options: Any
    ) -> None:
        self.method = method
        self.estimator = make_estimator(SpacecraftConfig.resolve(config), method, **options)
        self.events: list[tuple] = []

    def feed(self, t: float, gyro: Any, wheel_speeds: Any, wheel_cmds: Any) -> Any:
        """One row."""
        step = self.estimator.step(t, gyro, wheel_speeds, wheel_cmds)
        self.events.extend((step.t, *e) for e in step.events)
        return step
