"""Reading recorded telemetry from CSV or Parquet, whole or in chunks.

Columns: ``t``; ``wx, wy, wz`` (gyro, rad/s); optional ``q1..q4``;
``rw1_speed .. rwN_speed`` (rad/s); ``rw1_cmd .. rwN_cmd`` (N m, issued at
``t`` and held over ``[t, t + dt)``). The wheel count comes from the columns.
The time ``t`` is in **seconds** (any origin), or ISO-8601 timestamps
(``2026-03-01T12:00:00.100Z``; without a zone they are UTC), which become
seconds since the first sample (the first timestamp is kept as
:attr:`Telemetry.epoch`).

Checks, each failing with a :class:`~memmae.errors.TelemetryError` naming
the file, the row (1-based data row; the CSV line is one more for the
header) and the column: a duplicated column name, non-numeric cells, a
boolean column, a column with no value at all, a missing or non-finite
time, duplicated or decreasing times, missing columns, an empty file, and,
when the configuration's sample time is given, a median time step that is
not it (a time column in milliseconds fails here). Steps within 1 % of the
sample time are jitter, longer ones are gaps (counted, never interpolated:
the estimators restart after them). NaN measurements are kept as NaN (the
estimators skip that update and count it); wild values (infinite, beyond
the sensor's range) are left for the estimators' screen, which rejects and
counts them. A missing or infinite command is replaced by the previous one
(by zero on the first row) and that row's measurements are marked missing,
so its update is skipped.

:func:`iter_telemetry` reads a file in chunks of ``chunk_rows`` rows (bounded
memory for files of any size); :func:`read_telemetry` is the whole file.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .columns import ColumnMap
from .errors import TelemetryError

__all__ = ["Telemetry", "iter_telemetry", "read_telemetry"]

#: A time step within this fraction of the sample time is jitter.
JITTER = 0.01
#: Rows per chunk of :func:`iter_telemetry`.
CHUNK_ROWS = 50_000
_NA = ["", "nan", "NaN", "NA"]
#: Decimals of the times written to CSV (ns): ``k * dt`` is written as
#: ``14.1``, not ``14.100000000000001``. Parquet and JSON keep every bit.
TIME_DECIMALS = 9


def csv_times(t: Any) -> np.ndarray:
    """Times for a CSV file people read: on the sample grid, to the ns."""
    return np.round(np.asarray(t, dtype=float), TIME_DECIMALS)


@dataclass
class Telemetry:
    """Telemetry arrays in SI units (rows are samples) and what the reader found.

    Attributes:
        t: sample times (n,), s (since the first ISO timestamp when the file had them).
        gyro: body rate (n, 3), rad/s; NaN where missing.
        wheel_speed: tachometer speeds (n, N), rad/s; NaN where missing.
        cmd: torque commands (n, N), N m, each held over the next sample.
        attitude: measured quaternion (n, 4), or ``None``.
        dt: the sample time (median time step), s.
        gaps: gaps in the time column.
        missing_samples: samples missing in the gaps.
        nan_rows: rows with a missing measurement or command.
        source: the file (or ``DataFrame``, ``arrays``) read.
        epoch: the first ISO-8601 timestamp, when the time column had them.
        first_row: 1-based row of this chunk's first row in the file.
    """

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
    #: The first ISO-8601 timestamp when the file's time column has them.
    epoch: str | None = None
    #: 1-based row number of this chunk's first row in the file.
    first_row: int = field(default=1)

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


def _check_columns(columns: list[str], source: str, wheels: int | None) -> tuple[int, list[str]]:
    seen: set[str] = set()
    for c in columns:
        if c in seen:
            raise TelemetryError(f"{source}: column {c} appears twice in the header")
        seen.add(c)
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
    return n, quats


def _numeric(frame: Any, column: str, source: str, row0: int, label: str = "") -> np.ndarray:
    """Column ``column`` of ``frame`` as floats; errors name ``label``
    (the file's own name of the column) or ``column``."""
    import pandas as pd

    col = frame[column]
    column = label or column
    if pd.api.types.is_bool_dtype(col.dtype):
        raise TelemetryError(f"{source}: column {column}: boolean values, expected numbers")
    if pd.api.types.is_numeric_dtype(col.dtype):
        return col.to_numpy(dtype=float)
    values = pd.to_numeric(col, errors="coerce")
    bad = values.isna() & col.notna() & (col.astype(str).str.strip() != "")
    if bad.any():
        k = int(np.flatnonzero(bad.to_numpy())[0])
        raise TelemetryError(
            f"{source}: row {row0 + k}, column {column}: {col.iloc[k]!r} is not a number"
        )
    return values.to_numpy(dtype=float)


def check_sample_time(dt: float, config_dt: float, source: str, iso: bool = False) -> None:
    """Refuses telemetry whose sample time ``dt`` (the median time step, s)
    is not the configuration's ``sensors.dt`` within :data:`JITTER`."""
    if abs(dt - config_dt) > JITTER * config_dt:
        unit = "ISO-8601 timestamps" if iso else "t, which must be in seconds"
        raise TelemetryError(
            f"{source}: the telemetry's sample time is {dt:g} s (median time step "
            f"of {unit}) but the configuration's sensors.dt is {config_dt:g} s"
        )


class _Reader:
    """State carried from one chunk to the next."""

    def __init__(
        self,
        source: str,
        wheels: int | None,
        dt: float | None,
        columns: ColumnMap | None = None,
    ) -> None:
        self.source = source
        self.map = columns or ColumnMap()
        self.positions: list[int] = []
        self.wheels = wheels
        self.config_dt = dt
        self.row = 1
        self.prev_t: float | None = None
        self.prev_cmd: np.ndarray | None = None
        self.dt: float | None = None
        self.iso: bool | None = None
        self.epoch_ns: int | None = None
        self.epoch: str | None = None
        self.seen_value: dict[str, bool] = {}
        self.columns: list[str] = []
        self.n = 0
        self.quats: list[str] = []

    def header(self, columns: list[Any]) -> None:
        names = [str(c).strip() for c in columns]
        m = self.map
        for src in m.rename:
            if src not in names:
                shown = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
                raise TelemetryError(
                    f"{self.source}: column {src!r} named in {m.source} is not in the file "
                    f"(its columns: {shown})"
                )
        # a mapped column replaces an unmapped one of memmae's name
        targets = set(m.rename.values())
        self.positions = [i for i, c in enumerate(names) if c in m.rename or c not in targets]
        self.columns = [m.rename.get(names[i], names[i]) for i in self.positions]
        try:
            self.n, self.quats = _check_columns(self.columns, self.source, self.wheels)
        except TelemetryError as e:
            if "missing column" not in str(e):
                raise
            raise TelemetryError(
                f"{e}; columns of other names or units can be mapped (--columns FILE, "
                "memmae.columns.ColumnMap)"
            ) from None
        names = ["wx", "wy", "wz"] + [f"rw{i}_speed" for i in range(1, self.n + 1)]
        self.seen_value = dict.fromkeys(names, False)

    def _values(self, frame: Any, column: str) -> np.ndarray:
        """Column ``column`` (memmae's name) in SI units."""
        v = _numeric(frame, column, self.source, self.row, self.map.file_column(column))
        f = self.map.factor(column)
        return v if f == 1.0 else v * f

    def _time(self, frame: Any) -> np.ndarray:
        import pandas as pd

        src, row0 = self.source, self.row
        tname = self.map.file_column("t")
        col = frame["t"]
        if self.iso is None:
            first = col.dropna()
            first = first.iloc[0] if len(first) else ""
            self.iso = (
                isinstance(first, str)
                and pd.isna(pd.to_numeric(pd.Series([first]), errors="coerce")).all()
                and re.match(r"\s*\d{4}-\d{2}-\d{2}", first) is not None
            ) or pd.api.types.is_datetime64_any_dtype(col.dtype)
        if not self.iso and self.map.iso:
            raise TelemetryError(
                f"{src}: row {row0}, column {tname}: {col.iloc[0]!r} is not an ISO-8601 "
                f'timestamp (time.unit = "iso" in {self.map.source})'
            )
        if not self.iso:
            t = self._values(frame, "t")
        else:
            ts = pd.to_datetime(col, utc=True, format="ISO8601", errors="coerce")
            bad = ts.isna()
            if bad.any():
                k = int(np.flatnonzero(bad.to_numpy())[0])
                raise TelemetryError(
                    f"{src}: row {row0 + k}, column {tname}: {col.iloc[k]!r} is neither a "
                    "number of seconds nor an ISO-8601 timestamp"
                )
            ns = ts.to_numpy(dtype="datetime64[ns]").astype(np.int64)
            if self.epoch_ns is None:
                self.epoch_ns = int(ns[0])
                self.epoch = str(ts.iloc[0].isoformat())
            t = (ns - self.epoch_ns) / 1e9
        bad_t = np.flatnonzero(~np.isfinite(t))
        if len(bad_t):
            raise TelemetryError(
                f"{src}: row {row0 + bad_t[0]}, column {tname}: missing or non-finite time "
                "(t must be in seconds, or ISO-8601 timestamps)"
            )
        return t

    def chunk(self, frame: Any) -> Telemetry:
        src, row0 = self.source, self.row
        if len(self.positions) != len(frame.columns):
            frame = frame.iloc[:, self.positions]
        frame = frame.set_axis(self.columns, axis=1)
        t = self._time(frame)
        tname = self.map.file_column("t")
        full = t if self.prev_t is None else np.concatenate([[self.prev_t], t])
        steps = np.diff(full)
        offset = 0 if self.prev_t is None else 1  # steps[j] ends at row row0 + j + 1 - offset
        bad = np.flatnonzero(steps <= 0)
        if len(bad):
            j = int(bad[0])
            k = j + 1 - offset
            what = "duplicated" if steps[j] == 0 else "decreasing"
            raise TelemetryError(
                f"{src}: row {row0 + k}, column {tname}: {what} time {full[j + 1]!r} "
                f"after {full[j]!r}"
            )
        if self.dt is None:
            if len(steps):
                self.dt = float(np.median(steps))
                if self.config_dt is not None:
                    check_sample_time(self.dt, self.config_dt, src, bool(self.iso))
            else:
                self.dt = self.config_dt or 0.1
        dt = self.dt
        ratio = steps / dt
        irregular = np.flatnonzero(
            np.abs(ratio - np.round(ratio)) > JITTER * np.maximum(1.0, np.round(ratio))
        )
        if len(irregular):
            j = int(irregular[0])
            raise TelemetryError(
                f"{src}: row {row0 + j + 1 - offset}, column {tname}: time step {steps[j]!r} s is "
                f"neither the sample time {dt!r} s (within 1 %) nor a whole number of samples"
            )
        big = ratio[ratio > 1.5]
        gaps = len(big)
        missing = int(np.round(big).sum()) - gaps

        n = self.n
        gyro = np.column_stack([self._values(frame, c) for c in ("wx", "wy", "wz")])
        speed = np.column_stack([self._values(frame, f"rw{i}_speed") for i in range(1, n + 1)])
        cmd = np.column_stack([self._values(frame, f"rw{i}_cmd") for i in range(1, n + 1)])
        attitude = (
            np.column_stack([self._values(frame, c) for c in self.quats]) if self.quats else None
        )
        for j, c in enumerate(("wx", "wy", "wz")):
            self.seen_value[c] = self.seen_value[c] or bool((~np.isnan(gyro[:, j])).any())
        for i in range(n):
            c = f"rw{i + 1}_speed"
            self.seen_value[c] = self.seen_value[c] or bool((~np.isnan(speed[:, i])).any())
        # a missing or infinite command: the previous one is held, the row skipped
        bad_cmd = ~np.isfinite(cmd)
        nan_cmd = bad_cmd.any(axis=1)
        prev = self.prev_cmd if self.prev_cmd is not None else np.zeros(n)
        for k in np.flatnonzero(nan_cmd):
            before = cmd[k - 1] if k > 0 else prev
            cmd[k] = np.where(bad_cmd[k], before, cmd[k])
        speed[nan_cmd] = np.nan
        nan_rows = int((np.isnan(gyro).any(axis=1) | np.isnan(speed).any(axis=1)).sum())
        self.prev_t = float(t[-1])
        self.prev_cmd = cmd[-1].copy()
        self.row += len(t)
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
            source=src,
            epoch=self.epoch,
            first_row=row0,
        )

    def finish(self) -> None:
        if self.row == 1:
            raise TelemetryError(f"{self.source}: no data rows")
        for c, seen in self.seen_value.items():
            if not seen:
                raise TelemetryError(
                    f"{self.source}: column {self.map.file_column(c)}: no value in any row"
                )


def _csv_header(p: Path, source: str) -> list[str]:
    try:
        with p.open(newline="", encoding="utf-8-sig") as f:
            header = next(csv.reader(f), None)
    except UnicodeDecodeError:
        raise TelemetryError(f"{source}: not a text CSV file (expected UTF-8)") from None
    if header is None:
        raise TelemetryError(f"{source}: the file is empty")
    return header


#: What :func:`read_telemetry` and :func:`iter_telemetry` read: a file
#: path, a pandas DataFrame, a mapping of column names (``"t"``, ``"wx"``,
#: ``"rw1_speed"``, ...) or of arrays (``t`` (n,), ``gyro`` (n, 3),
#: ``wheel_speed`` (n, N), ``cmd`` (n, N)) to values, or the tuple
#: ``(t, gyro, wheel_speed, cmd)``.
TelemetrySource = Any

_ARRAY_KEYS = ("t", "gyro", "wheel_speed", "cmd")


def _frame_from_arrays(data: Any) -> Any:
    """A DataFrame with memmae's columns from arrays (see :data:`TelemetrySource`)."""
    import pandas as pd

    if isinstance(data, tuple):
        if len(data) != 4:
            raise TelemetryError(
                f"telemetry: expected the tuple (t, gyro, wheel_speed, cmd), got {len(data)} items"
            )
        data = dict(zip(_ARRAY_KEYS, data, strict=False))
    if not any(k in data for k in ("gyro", "wheel_speed", "cmd")):
        return pd.DataFrame({str(k): np.asarray(v) for k, v in data.items()})
    for k in data:
        if k not in (*_ARRAY_KEYS, "attitude"):
            raise TelemetryError(
                f"telemetry: unknown array {k!r} (expected t, gyro, wheel_speed, cmd, attitude)"
            )
    cols: dict[str, Any] = {}
    t = np.asarray(data.get("t"))
    if "t" not in data or t.ndim != 1:
        raise TelemetryError("telemetry: t: expected a 1-D array of times (s)")
    cols["t"] = t
    width = {"gyro": 3, "attitude": 4}
    names = {
        "gyro": lambda j: ("wx", "wy", "wz")[j],
        "wheel_speed": lambda j: f"rw{j + 1}_speed",
        "cmd": lambda j: f"rw{j + 1}_cmd",
        "attitude": lambda j: f"q{j + 1}",
    }
    wheels = []
    for key, name in names.items():
        if key not in data:
            if key == "attitude":
                continue
            raise TelemetryError(f"telemetry: missing array {key}")
        a = np.asarray(data[key], dtype=float)
        if a.ndim != 2 or a.shape[0] != len(t) or (key in width and a.shape[1] != width[key]):
            want = f"({len(t)}, {width[key]})" if key in width else f"({len(t)}, N)"
            raise TelemetryError(f"telemetry: {key}: expected shape {want}, got {a.shape}")
        if key not in width:
            wheels.append(a.shape[1])
        for j in range(a.shape[1]):
            cols[name(j)] = a[:, j]
    if wheels[0] != wheels[1]:
        raise TelemetryError(
            f"telemetry: wheel_speed has {wheels[0]} wheels but cmd has {wheels[1]}"
        )
    return pd.DataFrame(cols)


def iter_telemetry(
    source: TelemetrySource,
    wheels: int | None = None,
    dt: float | None = None,
    chunk_rows: int = CHUNK_ROWS,
    *,
    columns: ColumnMap | str | Path | None = None,
) -> Iterator[Telemetry]:
    """The telemetry as consecutive :class:`Telemetry` chunks of at most
    ``chunk_rows`` rows.

    Args:
        source: a ``.csv`` or ``.parquet`` path, a pandas DataFrame, or
            arrays (see :data:`TelemetrySource`).
        wheels: the configuration's wheel count N, checked against the columns.
        dt: the configuration's ``sensors.dt`` (s), checked against the
            telemetry's median time step.
        chunk_rows: rows per chunk (bounded memory for files of any size).
        columns: a :class:`~memmae.columns.ColumnMap` or the path of its
            TOML file, for columns of other names or units.

    A check that needs the whole telemetry (a column without any value)
    fails after the last chunk."""
    import pandas as pd

    cmap = ColumnMap.load(columns) if isinstance(columns, (str, Path)) else columns
    if isinstance(source, (str, Path)):
        yield from _iter_file(Path(source), wheels, dt, chunk_rows, cmap)
        return
    if isinstance(source, pd.DataFrame):
        frame, name = source, "DataFrame"
    elif isinstance(source, (dict, tuple)) or hasattr(source, "keys"):
        frame, name = _frame_from_arrays(source), "arrays"
    else:
        raise TelemetryError(
            "telemetry: expected a file path, a pandas DataFrame or arrays "
            f"(t, gyro, wheel_speed, cmd), got {type(source).__name__}"
        )
    reader = _Reader(name, wheels, dt, cmap)
    reader.header(list(frame.columns))
    for a in range(0, len(frame), chunk_rows):
        yield reader.chunk(frame.iloc[a : a + chunk_rows])
    reader.finish()


def _iter_file(
    p: Path, wheels: int | None, dt: float | None, chunk_rows: int, cmap: ColumnMap | None
) -> Iterator[Telemetry]:
    import pandas as pd

    source = str(p)
    reader = _Reader(source, wheels, dt, cmap)
    try:
        if p.suffix.lower() in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            pf = pq.ParquetFile(p)
            reader.header(list(pf.schema_arrow.names))
            if pf.metadata.num_rows == 0:
                raise TelemetryError(f"{source}: no data rows")
            for batch in pf.iter_batches(batch_size=chunk_rows):
                if batch.num_rows:
                    yield reader.chunk(batch.to_pandas())
        else:
            header = _csv_header(p, source)
            reader.header(header)
            chunks = pd.read_csv(
                p,
                dtype=str,
                keep_default_na=False,
                na_values=_NA,
                chunksize=chunk_rows,
                encoding="utf-8-sig",
            )
            with chunks:
                for frame in chunks:
                    if len(frame) == 0:
                        continue
                    if len(frame.columns) != len(header):
                        raise TelemetryError(f"{source}: the rows do not match the header")
                    yield reader.chunk(frame)
    except FileNotFoundError:
        raise TelemetryError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise TelemetryError(f"{source}: is a folder, expected a telemetry file") from None
    except pd.errors.EmptyDataError:
        raise TelemetryError(f"{source}: the file is empty") from None
    except (OSError, ValueError, pd.errors.ParserError) as e:
        if isinstance(e, TelemetryError):
            raise
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise TelemetryError(f"{source}: cannot read: {msg}") from None
    reader.finish()


def read_telemetry(
    source: TelemetrySource,
    wheels: int | None = None,
    dt: float | None = None,
    *,
    columns: ColumnMap | str | Path | None = None,
) -> Telemetry:
    """The whole telemetry from a file, a DataFrame or arrays, converted to
    SI (arguments as :func:`iter_telemetry`)."""
    if isinstance(source, Telemetry):
        return source
    parts = list(iter_telemetry(source, wheels, dt, columns=columns))
    if len(parts) == 1:
        return parts[0]
    first = parts[0]
    att = [p.attitude for p in parts]
    return Telemetry(
        t=np.concatenate([p.t for p in parts]),
        gyro=np.concatenate([p.gyro for p in parts]),
        wheel_speed=np.concatenate([p.wheel_speed for p in parts]),
        cmd=np.concatenate([p.cmd for p in parts]),
        attitude=None if att[0] is None else np.concatenate(att),  # type: ignore[arg-type]
        dt=first.dt,
        gaps=sum(p.gaps for p in parts),
        missing_samples=sum(p.missing_samples for p in parts),
        nan_rows=sum(p.nan_rows for p in parts),
        source=first.source,
        epoch=first.epoch,
    )
