"""Scenarios as data: maneuvers, faults, duration. The built-in ones are the
paper's (:data:`SCENARIOS`); :meth:`Scenario.load` reads your own from a TOML
file (``memmae simulate --scenario FILE.toml``)::

    name = "rehearsal"
    duration = 300.0              # s
    spacecraft = "pyramid4"       # optional: a preset or a TOML path (relative to this file)
    description = "slew, then a sinusoid; RW2 dies, RW1's bearing wears"

    [[maneuvers]]                 # without maneuvers the spacecraft holds its attitude
    kind = "target"               # go to [roll, pitch, yaw] deg (3-2-1) and hold
    euler_deg = [40.0, -60.0, 80.0]

    [[maneuvers]]
    kind = "sinusoidal"           # each angle amplitude_deg[i] * sin(2 pi (t - start) / period[i])
    start = 120.0                 # s; the first maneuver starts at 0
    amplitude_deg = [20.0, 15.0, 25.0]
    period = [30.0, 40.0, 50.0]

    [[faults]]
    kind = "dead"                 # dead, gain, bias, viscous or coulomb
    wheel = 2                     # 1-based
    onset = 60.0                  # s
    end = 90.0                    # s; omit for a fault that lasts

    [[faults]]
    kind = "viscous"
    wheel = 1
    magnitude = 4e-4              # the new b, N m s/rad
    onset = 150.0

``magnitude`` is, by kind: ``gain`` the ratio on the motor constant (0.5:
half the torque), ``bias`` the added torque (N m), ``viscous`` the new
viscous coefficient (N m s/rad), ``coulomb`` the new Coulomb torque (N m);
``dead`` takes none. Wheels are 1-based here, as everywhere a user sees them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import _core
from .config import read_toml
from .errors import InputError

__all__ = ["FAULT_KINDS", "SCENARIOS", "FaultSpec", "Maneuver", "Scenario", "get_scenario"]

#: Fault kinds of the core (``memmae._core.FAULT_KINDS``), in its order.
FAULT_KINDS: tuple[str, ...] = tuple(_core.FAULT_KINDS)


@dataclass(frozen=True)
class Maneuver:
    """``target`` (go to ``euler_deg`` and hold) or ``sinusoidal``.

    For ``sinusoidal`` each Euler angle is ``amplitude_deg[i] * sin(2 pi t / period[i])``.
    Euler angles are ``[roll, pitch, yaw]`` in degrees, sequence 3-2-1.
    """

    kind: str = "sinusoidal"
    euler_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    amplitude_deg: tuple[float, float, float] = (20.0, 15.0, 25.0)
    period: tuple[float, float, float] = (30.0, 40.0, 50.0)
    #: When this maneuver takes over from the one before, s (0 for the first).
    start: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("target", "sinusoidal"):
            raise InputError(f"maneuver.kind: expected target or sinusoidal, got {self.kind!r}")

    @classmethod
    def target(cls, roll: float, pitch: float, yaw: float) -> Maneuver:
        """Go to and hold ``[roll, pitch, yaw]`` degrees."""
        return cls(kind="target", euler_deg=(roll, pitch, yaw))

    def to_core(self) -> tuple[str, list[float], list[float]]:
        """The ``(kind, a, b)`` triple that ``_core.Simulator`` takes."""
        if self.kind == "target":
            return ("target", list(self.euler_deg), [0.0, 0.0, 0.0])
        return ("sinusoidal", list(self.amplitude_deg), list(self.period))


@dataclass(frozen=True)
class FaultSpec:
    """A fault on ``wheel`` (1-based) active on ``[onset, end)``.

    ``magnitude`` is: ``gain`` the factor alpha on K; ``viscous`` the new b
    (N m s/rad); ``coulomb`` the new c (N m); ``bias`` the added torque (N m);
    unused for ``dead``.
    """

    wheel: int
    kind: str
    onset: float
    end: float | None = None
    magnitude: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise InputError(
                f"fault.kind: expected one of {', '.join(FAULT_KINDS)}, got {self.kind!r}"
            )
        if self.wheel < 1:
            raise InputError(f"fault.wheel: wheels are numbered from 1, got {self.wheel}")
        if self.end is not None and self.end <= self.onset:
            raise InputError(f"fault.end: must be after the onset ({self.end} <= {self.onset})")

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t``."""
        return t >= self.onset and (self.end is None or t < self.end)

    def to_core(self) -> tuple[int, str, float, float, float | None]:
        """The tuple that ``_core.Simulator`` takes."""
        return (self.wheel, self.kind, float(self.magnitude), float(self.onset), self.end)


@dataclass(frozen=True)
class Scenario:
    """A named scenario: maneuver, faults and duration (s); ``later`` are
    maneuvers that take over at their ``start`` times; ``spacecraft`` is
    the preset name or TOML path the scenario is meant for, if any."""

    name: str
    maneuver: Maneuver
    faults: tuple[FaultSpec, ...] = field(default_factory=tuple)
    duration: float = 150.0
    description: str = ""
    later: tuple[Maneuver, ...] = ()
    spacecraft: str | None = None

    @property
    def maneuvers(self) -> tuple[Maneuver, ...]:
        """Every maneuver in time order."""
        return (self.maneuver, *self.later)

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Reads a scenario TOML file (format in this module's docstring);
        a mistake raises :class:`~memmae.errors.InputError` naming the file
        and the key (``faults[2].wheel``)."""
        p = Path(path)
        doc = read_toml(p, InputError)
        try:
            return _scenario_from_dict(doc, p)
        except InputError as e:
            raise InputError(f"{p}: {e}") from None


def _dead(wheels: tuple[int, ...], onset: float, end: float) -> tuple[FaultSpec, ...]:
    return tuple(FaultSpec(w, "dead", onset, end) for w in wheels)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "slew",
            Maneuver.target(60.0, 40.0, 80.0),
            duration=60.0,
            description="slew [0,0,0] -> [60,40,80] deg, no fault (paper Figs. 4-6)",
        ),
        Scenario(
            "pointing",
            Maneuver.target(40.0, -60.0, 80.0),
            duration=60.0,
            description="pointing to [40,-60,80] deg, no fault",
        ),
        Scenario(
            "detection",
            Maneuver(),
            _dead((1,), 15.0, 30.0)
            + _dead((1, 2), 45.0, 60.0)
            + _dead((2,), 75.0, 90.0)
            + _dead((2, 3), 105.0, 120.0),
            duration=150.0,
            description="sinusoidal maneuver with dead wheels (paper Table 3)",
        ),
        Scenario(
            "diagnosis",
            Maneuver.target(40.0, -60.0, 80.0),
            (FaultSpec(1, "viscous", 0.0, None, 4e-4),),
            duration=60.0,
            description="pointing; RW1 viscous friction 4e-6 -> 4e-4 from t = 0 (paper Table 4)",
        ),
        Scenario(
            "comparison",
            Maneuver(),
            _dead((1,), 14.0, 28.0) + _dead((2, 3), 44.0, 55.0),
            duration=70.0,
            description="sinusoidal; RW1 dead 14-28 s, RW2+RW3 dead 44-55 s (paper Tables 5-6)",
        ),
        Scenario(
            "nofault",
            Maneuver(),
            duration=150.0,
            description="sinusoidal maneuver, no fault",
        ),
    )
}


def _keys(table: Any, allowed: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InputError(f"{where}: expected a table")
    for k in table:
        if k not in allowed:
            raise InputError(
                f"{where}{'.' if where else ''}{k}: unknown key "
                f"(expected one of {', '.join(allowed)})"
            )
    return table


def _num(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{key}: expected a finite number, got {v!r}")
    return float(v)


def _vec3(v: Any, key: str) -> tuple[float, float, float]:
    if not isinstance(v, list) or len(v) != 3:
        raise InputError(f"{key}: expected 3 numbers, got {v!r}")
    a, b, c = (_num(x, f"{key}[{i}]") for i, x in enumerate(v))
    return (a, b, c)


def _scenario_from_dict(doc: dict[str, Any], path: Path) -> Scenario:
    _keys(doc, ("name", "duration", "spacecraft", "description", "maneuvers", "faults"), "")
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise InputError(f"name: expected text, got {name!r}")
    if "duration" not in doc:
        raise InputError("duration: missing (the simulated time, s)")
    duration = _num(doc["duration"], "duration")
    if duration <= 0:
        raise InputError(f"duration: must be positive, got {duration}")
    spacecraft = doc.get("spacecraft")
    if spacecraft is not None:
        if not isinstance(spacecraft, str):
            raise InputError(
                f"spacecraft: expected a preset name or a TOML path, got {spacecraft!r}"
            )
        if spacecraft.endswith(".toml") and not Path(spacecraft).is_absolute():
            spacecraft = str(path.parent / spacecraft)
    maneuvers = []
    raw = doc.get("maneuvers", [])
    if not isinstance(raw, list):
        raise InputError("maneuvers: expected an array of tables ([[maneuvers]])")
    for i, m in enumerate(raw, start=1):
        key = f"maneuvers[{i}]"
        _keys(m, ("kind", "start", "euler_deg", "amplitude_deg", "period"), key)
        kind = m.get("kind")
        start = _num(m.get("start", 0.0), f"{key}.start")
        if i == 1 and start != 0.0:
            raise InputError(f"{key}.start: the first maneuver starts at 0, got {start}")
        if i > 1 and start <= maneuvers[-1].start:
            raise InputError(f"{key}.start: must be after the previous maneuver's start")
        if kind == "target":
            if "euler_deg" not in m:
                raise InputError(f"{key}.euler_deg: missing (the target [roll, pitch, yaw], deg)")
            for k in ("amplitude_deg", "period"):
                if k in m:
                    raise InputError(f"{key}.{k}: not a key of a target maneuver")
            maneuvers.append(
                Maneuver(kind, euler_deg=_vec3(m["euler_deg"], f"{key}.euler_deg"), start=start)
            )
        elif kind == "sinusoidal":
            if "euler_deg" in m:
                raise InputError(f"{key}.euler_deg: not a key of a sinusoidal maneuver")
            args: dict[str, Any] = {}
            for k in ("amplitude_deg", "period"):
                if k in m:
                    args[k] = _vec3(m[k], f"{key}.{k}")
            if any(p <= 0 for p in args.get("period", (1.0,))):
                raise InputError(f"{key}.period: every period must be positive")
            maneuvers.append(Maneuver(kind, start=start, **args))
        else:
            raise InputError(f"{key}.kind: expected target or sinusoidal, got {kind!r}")
    if not maneuvers:
        maneuvers.append(Maneuver.target(0.0, 0.0, 0.0))
    faults = []
    raw = doc.get("faults", [])
    if not isinstance(raw, list):
        raise InputError("faults: expected an array of tables ([[faults]])")
    for i, f in enumerate(raw, start=1):
        key = f"faults[{i}]"
        _keys(f, ("kind", "wheel", "magnitude", "onset", "end"), key)
        kind = f.get("kind")
        if kind not in FAULT_KINDS:
            raise InputError(f"{key}.kind: expected one of {', '.join(FAULT_KINDS)}, got {kind!r}")
        wheel = f.get("wheel")
        if isinstance(wheel, bool) or not isinstance(wheel, int) or wheel < 1:
            raise InputError(f"{key}.wheel: expected a wheel number from 1, got {wheel!r}")
        if kind == "dead" and "magnitude" in f:
            raise InputError(f"{key}.magnitude: a dead wheel takes no magnitude")
        if kind != "dead" and "magnitude" not in f:
            raise InputError(f"{key}.magnitude: missing (the size of the {kind} fault)")
        if "onset" not in f:
            raise InputError(f"{key}.onset: missing (when the fault starts, s)")
        onset = _num(f["onset"], f"{key}.onset")
        end = None if "end" not in f else _num(f["end"], f"{key}.end")
        if end is not None and end <= onset:
            raise InputError(f"{key}.end: must be after the onset ({end} <= {onset})")
        faults.append(
            FaultSpec(wheel, kind, onset, end, _num(f.get("magnitude", 0.0), f"{key}.magnitude"))
        )
    return Scenario(
        name,
        maneuvers[0],
        tuple(faults),
        duration,
        str(doc.get("description", "")),
        later=tuple(maneuvers[1:]),
        spacecraft=spacecraft,
    )


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (see :data:`SCENARIOS`)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(
            f"unknown scenario {name!r} (expected one of {', '.join(SCENARIOS)})"
        ) from None
