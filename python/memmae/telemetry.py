"""Reading recorded telemetry (SPEC section 7) from CSV or Parquet.

Columns: ``t``; ``wx, wy, wz`` (gyro, rad/s); optional ``q1..q4``;
``rw1_speed .. rwN_speed`` (rad/s); ``rw1_cmd .. rwN_cmd`` (N m, issued at
``t`` and held over ``[t, t + dt)``). The wheel count comes from the columns.

Checks, each failing with a :class:`~memmae.errors.TelemetryError` naming
the row (1-based data row; the CSV line is one more for the header) and
column: non-numeric cells, a missing or non-finite time, duplicated or
decreasing times, missing columns, an empty file. Sample time is the median
time step; steps within 1 % of it are jitter, longer ones are gaps (counted,
never interpolated: the estimators integrate over the real interval). NaN
measurements are kept as NaN (the estimators skip that update and count it);
a NaN command is replaced by the previous one (by zero on the first row) and
that row's measurements are marked missing, so its update is skipped.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import TelemetryError

__all__ = ["Telemetry", "read_telemetry"]

JITTER = 0.01


@dataclass
class Telemetry:
    """Telemetry arrays (rows are samples) and what the reader found."""

    t: np.ndarray
    gyro: np.ndarray
    wheel_speed: np.ndarray
    cmd: np.ndarray
    attitude: np.ndarray | None
    dt: float
    gaps: int
    missing_samples: int
    nan_rows: int
    source: str = ""

    @property
    def wheel_count(self) -> int:
        """N, from the columns."""
        return self.wheel_speed.shape[1]

    def __len__(self) -> int:
        return len(self.t)


def _wheel_count(columns: list[str], source: str) -> int:
    speeds = sorted(int(m.group(1)) for c in columns if (m := re.fullmatch(r"rw(\d+)_speed", c)))
    if not speeds:
        raise TelemetryError(f"{source}: missing column rw1_speed (no wheel speed columns)")
    n = len(speeds)
    if speeds != list(range(1, n + 1)):
        missing = next(i for i in range(1, n + 2) if i not in speeds)
        raise TelemetryError(f"{source}: missing column rw{missing}_speed")
    return n


def _numeric(frame, column: str, source: str) -> np.ndarray:
    import pandas as pd

    col = frame[column]
    values = pd.to_numeric(col, errors="coerce")
    bad = values.isna() & col.notna() & (col.astype(str).str.strip() != "")
    if bad.any():
        k = int(np.flatnonzero(bad.to_numpy())[0])
        raise TelemetryError(
            f"{source}: row {k + 1}, column {column}: {col.iloc[k]!r} is not a number"
        )
    return values.to_numpy(dtype=float)


def read_telemetry(path: str | Path, wheels: int | None = None) -> Telemetry:
    """Reads a ``.csv`` or ``.parquet`` telemetry file; ``wheels`` checks N."""
    import pandas as pd

    p = Path(path)
    source = str(p)
    try:
        if p.suffix.lower() in (".parquet", ".pq"):
            frame = pd.read_parquet(p)
        else:
            frame = pd.read_csv(
                p, dtype=str, keep_default_na=False, na_values=["", "nan", "NaN", "NA"]
            )
    except FileNotFoundError:
        raise TelemetryError(f"{source}: no such file") from None
    except pd.errors.EmptyDataError:
        raise TelemetryError(f"{source}: the file is empty") from None
    except (OSError, ValueError) as e:
        raise TelemetryError(f"{source}: cannot read: {e}") from None
    if len(frame) == 0:
        raise TelemetryError(f"{source}: no data rows")
    columns = [str(c).strip() for c in frame.columns]
    frame.columns = columns
    for c in ("t", "wx", "wy", "wz"):
        if c not in columns:
            raise TelemetryError(f"{source}: missing column {c}")
    n = _wheel_count(columns, source)
    for i in range(1, n + 1):
        if f"rw{i}_cmd" not in columns:
            raise TelemetryError(f"{source}: missing column rw{i}_cmd")
    if wheels is not None and n != wheels:
        raise TelemetryError(
            f"{source}: the file has {n} wheels (rw1..rw{n}) but the configuration has {wheels}"
        )
    quats = [c for c in ("q1", "q2", "q3", "q4") if c in columns]
    if quats and len(quats) != 4:
        missing = next(c for c in ("q1", "q2", "q3", "q4") if c not in columns)
        raise TelemetryError(f"{source}: missing column {missing} (attitude needs q1..q4)")

    t = _numeric(frame, "t", source)
    bad_t = np.flatnonzero(~np.isfinite(t))
    if len(bad_t):
        raise TelemetryError(f"{source}: row {bad_t[0] + 1}, column t: missing or non-finite time")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if len(bad):
        k = int(bad[0]) + 1
        what = "duplicated" if steps[bad[0]] == 0 else "decreasing"
        raise TelemetryError(
            f"{source}: row {k + 1}, column t: {what} time {t[k]!r} after {t[k - 1]!r}"
        )
    dt = float(np.median(steps)) if len(steps) else 0.1
    ratio = steps / dt
    irregular = np.flatnonzero(
        np.abs(ratio - np.round(ratio)) > JITTER * np.maximum(1.0, np.round(ratio))
    )
    if len(irregular):
        k = int(irregular[0]) + 1
        raise TelemetryError(
            f"{source}: row {k + 1}, column t: time step {steps[k - 1]!r} s is neither the sample "
            f"time {dt!r} s (within 1 %) nor a whole number of samples"
        )
    big = ratio[ratio > 1.5]
    gaps = len(big)
    missing = int(np.round(big).sum()) - gaps

    gyro = np.column_stack([_numeric(frame, c, source) for c in ("wx", "wy", "wz")])
    speed = np.column_stack([_numeric(frame, f"rw{i}_speed", source) for i in range(1, n + 1)])
    cmd = np.column_stack([_numeric(frame, f"rw{i}_cmd", source) for i in range(1, n + 1)])
    attitude = np.column_stack([_numeric(frame, c, source) for c in quats]) if quats else None
    for name, arr in (("wx..wz", gyro), ("rwI_speed", speed), ("rwI_cmd", cmd)):
        if np.isinf(arr).any():
            k, j = np.argwhere(np.isinf(arr))[0]
            raise TelemetryError(
                f"{source}: row {k + 1}: infinite value in {name} (column {j + 1})"
            )
    nan_cmd = np.isnan(cmd).any(axis=1)
    if nan_cmd[0]:
        cmd[0] = np.where(np.isnan(cmd[0]), 0.0, cmd[0])
    for k in np.flatnonzero(nan_cmd):
        if k > 0:
            cmd[k] = np.where(np.isnan(cmd[k]), cmd[k - 1], cmd[k])
    speed[nan_cmd] = np.nan
    nan_rows = int((np.isnan(gyro).any(axis=1) | np.isnan(speed).any(axis=1)).sum())
    return Telemetry(
        t=t,
        gyro=gyro,
        wheel_speed=speed,
        cmd=cmd,
        attitude=attitude,
        dt=dt,
        gaps=gaps,
        missing_samples=missing,
        nan_rows=nan_rows,
        source=source,
    )
