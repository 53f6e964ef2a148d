"""The paper's scenarios (SPEC section 6) as data: maneuver, faults, duration.

Wheels are 1-based here, as everywhere a user sees them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import _core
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
    """A named scenario: maneuver, faults and duration (s)."""

    name: str
    maneuver: Maneuver
    faults: tuple[FaultSpec, ...] = field(default_factory=tuple)
    duration: float = 150.0
    description: str = ""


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


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name`` (see :data:`SCENARIOS`)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(
            f"unknown scenario {name!r} (expected one of {', '.join(SCENARIOS)})"
        ) from None
