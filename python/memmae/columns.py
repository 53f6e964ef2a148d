"""Column and unit mapping: telemetry whose columns have other names or
units than memmae's own (``memmae diagnose --columns FILE``).

A mapping is a small TOML file; every table and key is optional::

    [time]
    column = "utc"                 # default "t"
    unit = "iso"                   # s, ms, us or iso (default s; ISO text is detected)

    [gyro]                         # body rate, x y z
    columns = ["gx", "gy", "gz"]   # default wx, wy, wz
    unit = "deg/s"                 # rad/s, deg/s or rpm (default rad/s)

    [wheel_speed]                  # one column per wheel, RW1 first
    columns = ["rw1_rpm", "rw2_rpm", "rw3_rpm"]
    unit = "rpm"                   # rad/s, deg/s or rpm (default rad/s)

    [wheel_cmd]                    # motor torque commands, RW1 first
    columns = ["tq1", "tq2", "tq3"]
    unit = "mN m"                  # N m, mN m or uN m (default N m)

    [attitude]                     # optional quaternion, vector part first
    columns = ["qx", "qy", "qz", "qw"]

Columns that are not mapped keep memmae's names (``rw2_speed``). Values
are converted to SI as they are read; every check of the telemetry reader
then applies to the converted values and names the file's own column.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import read_toml
from .errors import InputError

__all__ = ["RATE_UNITS", "TIME_UNITS", "TORQUE_UNITS", "ColumnMap"]

#: Angular-rate units and their factor to rad/s.
RATE_UNITS: dict[str, float] = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": math.pi / 30.0}
#: Torque units and their factor to N m (``mNm``, ``mN*m`` and ``mN·m`` are accepted too).
TORQUE_UNITS: dict[str, float] = {"N m": 1.0, "mN m": 1e-3, "uN m": 1e-6}
#: Numeric time units and their factor to s; ``iso`` means ISO-8601 timestamps.
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": 1e-3, "us": 1e-6}

_GROUPS = {
    "gyro": ("wx", "wy", "wz"),
    "attitude": ("q1", "q2", "q3", "q4"),
}


def _torque_unit(text: str) -> str:
    """``mNm``, ``mN*m``, ``mN·m``, ``µN m`` -> the key of :data:`TORQUE_UNITS`."""
    t = text.replace("µ", "u").replace("*", " ").replace("·", " ").replace(".", " ")
    t = " ".join(t.split())
    if t.endswith("Nm"):
        t = t[:-2] + "N m"
    return t


@dataclass(frozen=True)
class ColumnMap:
    """Where each telemetry quantity is and in which unit.

    ``rename`` maps a file's column to memmae's name (``"gx": "wx"``);
    ``scale`` maps memmae's name to the factor that makes it SI;
    ``iso`` says the time column must hold ISO-8601 timestamps.
    """

    rename: dict[str, str] = field(default_factory=dict)
    scale: dict[str, float] = field(default_factory=dict)
    iso: bool = False
    source: str = "columns"

    @classmethod
    def load(cls, path: str | Path) -> ColumnMap:
        """Reads a mapping TOML file."""
        return cls.from_dict(read_toml(path, InputError), source=str(Path(path)))

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], source: str = "columns") -> ColumnMap:
        """Builds from the parsed TOML (or an equal dict); unknown tables,
        keys and units are errors naming them."""
        tables = ("time", "gyro", "wheel_speed", "wheel_cmd", "attitude")
        rename: dict[str, str] = {}
        scale: dict[str, float] = {}
        iso = False
        for name, table in doc.items():
            if name not in tables:
                raise InputError(
                    f"{source}: unknown table [{name}] (expected one of {', '.join(tables)})"
                )
            if not isinstance(table, Mapping):
                raise InputError(f"{source}: {name}: expected a table [{name}]")
            allowed = ("column", "unit") if name == "time" else ("columns", "unit")
            if name == "attitude":
                allowed = ("columns",)
            for key in table:
                if key not in allowed:
                    raise InputError(
                        f"{source}: {name}.{key}: unknown key (expected {' or '.join(allowed)})"
                    )
            if name == "time":
                if "column" in table:
                    rename[_text(table["column"], f"{source}: time.column")] = "t"
                if "unit" in table:
                    unit = _text(table["unit"], f"{source}: time.unit")
                    if unit == "iso":
                        iso = True
                    elif unit in TIME_UNITS:
                        scale["t"] = TIME_UNITS[unit]
                    else:
                        raise InputError(
                            f"{source}: time.unit: unknown unit {unit!r} "
                            f"(expected {', '.join(TIME_UNITS)} or iso)"
                        )
                continue
            if "columns" in table:
                cols = table["columns"]
                key = f"{source}: {name}.columns"
                if not isinstance(cols, list) or not cols:
                    raise InputError(f"{key}: expected a list of column names")
                names = [_text(c, key) for c in cols]
                if name in _GROUPS:
                    want = _GROUPS[name]
                    if len(names) != len(want):
                        raise InputError(
                            f"{key}: expected {len(want)} columns ({', '.join(want)}), "
                            f"got {len(names)}"
                        )
                else:
                    suffix = "speed" if name == "wheel_speed" else "cmd"
                    want = tuple(f"rw{i}_{suffix}" for i in range(1, len(names) + 1))
                for src, dst in zip(names, want, strict=False):
                    if src in rename:
                        raise InputError(f"{key}: column {src!r} is mapped twice")
                    rename[src] = dst
            if "unit" in table:
                unit = _text(table["unit"], f"{source}: {name}.unit")
                units = TORQUE_UNITS if name == "wheel_cmd" else RATE_UNITS
                key_unit = _torque_unit(unit) if name == "wheel_cmd" else unit
                if key_unit not in units:
                    raise InputError(
                        f"{source}: {name}.unit: unknown unit {unit!r} "
                        f"(expected {', '.join(units)})"
                    )
                scale[name] = units[key_unit]
        return cls(rename=rename, scale=scale, iso=iso, source=source)

    def factor(self, canonical: str) -> float:
        """The factor to SI for memmae's column ``canonical``."""
        if canonical == "t":
            return self.scale.get("t", 1.0)
        if canonical in ("wx", "wy", "wz"):
            return self.scale.get("gyro", 1.0)
        if canonical.endswith("_speed"):
            return self.scale.get("wheel_speed", 1.0)
        if canonical.endswith("_cmd"):
            return self.scale.get("wheel_cmd", 1.0)
        return 1.0

    def file_column(self, canonical: str) -> str:
        """The file's name for memmae's column ``canonical``."""
        for src, dst in self.rename.items():
            if dst == canonical:
                return src
        return canonical


def _text(v: Any, key: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise InputError(f"{key}: expected a column name or unit as text, got {v!r}")
    return v.strip()
