"""Spacecraft configuration: presets, TOML reading and writing, validation.

The TOML format (every key, its unit and range: the configuration docs, or
``memmae config template``)::

    [spacecraft]
    inertia = [[10.0, 0.0, 0.0], [0.0, 12.0, 0.0], [0.0, 0.0, 8.0]]
    sign_eps = 0.05            # smooth-sign width W_eps, rad/s

    [[wheels]]                 # one table per wheel, in wheel order (RW1 first)
    axis = [1.0, 0.0, 0.0]
    inertia = 0.01
    motor_constant = 0.04
    max_current = 5.0
    max_speed = 628.3185307179587
    viscous = 4e-06
    coulomb = 0.002
    stribeck = 0.001
    stribeck_speed = 5.0

    [sensors]
    dt = 0.1
    gyro_noise = 1e-05
    gyro_bias = [5e-06, -5e-06, 5e-06]
    wheel_speed_noise = 0.05
    attitude_noise = 4.8e-05
    gyro_range = 7.0          # rad/s; a larger body rate is rejected as wild
    stuck_samples = 2         # samples of one exact value that make a sensor stuck (0: off)
    gap_samples = 5           # samples without data after which the estimators restart

    [detector]                 # optional estimator tuning, passed through
    [diagnoser]

Every field defaults to the reference spacecraft (:meth:`SpacecraftConfig.reference`);
a file without ``[[wheels]]`` gets the reference triad. Unknown keys, wrong shapes and
non-finite or non-physical values raise :class:`~memmae.errors.ConfigError`
naming the key (wheels 1-based: ``wheels[2].viscous``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .errors import ConfigError, MemmaeError

__all__ = ["KEYS", "PRESETS", "SensorConfig", "SpacecraftConfig", "WheelConfig", "template"]

RPM = math.pi / 30.0
#: The built-in spacecraft, by name.
PRESETS = ("reference", "pyramid4")


@dataclass(frozen=True)
class WheelConfig:
    """One reaction wheel (SI units; accepted ranges: :data:`KEYS`).

    Attributes:
        axis: spin axis in body axes (unit vector).
        inertia: rotor inertia about the spin axis, kg m^2.
        motor_constant: motor torque constant K, N m/A.
        max_current: largest motor current, A (torque limit ``K i_max``).
        max_speed: largest wheel speed, rad/s.
        viscous: viscous friction coefficient b, N m s/rad.
        coulomb: Coulomb friction torque c, N m.
        stribeck: extra static friction at rest d, N m.
        stribeck_speed: speed over which the Stribeck term decays, rad/s.
    """

    axis: tuple[float, float, float]
    inertia: float = 0.01
    motor_constant: float = 0.04
    max_current: float = 5.0
    max_speed: float = 6000.0 * RPM
    viscous: float = 4e-6
    coulomb: float = 2e-3
    stribeck: float = 1e-3
    stribeck_speed: float = 5.0

    @property
    def max_torque(self) -> float:
        """Largest motor torque ``K i_max``, N m."""
        return self.motor_constant * self.max_current


@dataclass(frozen=True)
class SensorConfig:
    """Sample time, sensor noise and the estimators' screen.

    Attributes:
        dt: sample time of the telemetry and the estimators, s.
        gyro_noise: gyro white-noise standard deviation per sample, rad/s.
        gyro_bias: constant gyro bias per axis, rad/s (simulator).
        wheel_speed_noise: tachometer noise standard deviation, rad/s.
        attitude_noise: star-tracker noise per axis, rad (simulator).
        gyro_range: largest body rate the gyro measures, rad/s.
        stuck_samples: exact repeats that make a sensor stuck (0: off).
        gap_samples: sample times without data after which the estimators restart.
    """

    dt: float = 0.1
    gyro_noise: float = 1e-5
    gyro_bias: tuple[float, float, float] = (5e-6, -5e-6, 5e-6)
    wheel_speed_noise: float = 0.05
    attitude_noise: float = 4.8e-5
    #: Screening of the telemetry by the estimators (not used by the simulator).
    gyro_range: float = 7.0
    stuck_samples: int = 2
    gap_samples: float = 5.0


def _reference_wheels() -> tuple[WheelConfig, ...]:
    return tuple(WheelConfig(axis=a) for a in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))


@dataclass(frozen=True)
class SpacecraftConfig:
    """A spacecraft: inertia including the wheels, wheels, sensors, tuning.

    Attributes:
        inertia: inertia of the whole spacecraft, wheels included, in body
            axes (3 x 3), kg m^2.
        wheels: the wheels, RW1 first (3 to 8).
        sensors: sample time, noise, screen.
        sign_eps: width of the friction model's smooth sign, rad/s.
        detector: step-1 tuning by key (``[detector]``).
        diagnoser: step-2 tuning by key (``[diagnoser]``).
    """

    inertia: tuple[tuple[float, float, float], ...] = (
        (10.0, 0.0, 0.0),
        (0.0, 12.0, 0.0),
        (0.0, 0.0, 8.0),
    )
    wheels: tuple[WheelConfig, ...] = field(default_factory=_reference_wheels)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    sign_eps: float = 0.05
    detector: dict[str, Any] = field(default_factory=dict)
    diagnoser: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _validate(self)

    # -- presets ---------------------------------------------------------
    @classmethod
    def reference(cls) -> SpacecraftConfig:
        """The reference 3-wheel microsatellite of the method docs: Reference spacecraft."""
        return cls()

    @classmethod
    def pyramid4(cls) -> SpacecraftConfig:
        """The reference microsatellite with a 4-wheel pyramid (54.74 deg from z)."""
        tilt = math.acos(1.0 / math.sqrt(3.0))
        wheels = tuple(
            WheelConfig(
                axis=(
                    math.sin(tilt) * math.cos(math.radians(az)),
                    math.sin(tilt) * math.sin(math.radians(az)),
                    math.cos(tilt),
                )
            )
            for az in (45.0, 135.0, 225.0, 315.0)
        )
        return cls(wheels=wheels)

    @classmethod
    def preset(cls, name: str) -> SpacecraftConfig:
        """``reference`` or ``pyramid4``."""
        presets = {"reference": cls.reference, "pyramid4": cls.pyramid4}
        if name not in presets:
            raise ConfigError(
                f"unknown spacecraft preset {name!r} (expected reference or pyramid4)"
            )
        return presets[name]()

    @classmethod
    def resolve(cls, spec: SpacecraftConfig | str | Path) -> SpacecraftConfig:
        """A configuration from itself, a preset name (``reference``,
        ``pyramid4``) or the path of a TOML file."""
        if isinstance(spec, SpacecraftConfig):
            return spec
        if isinstance(spec, str) and spec in PRESETS:
            return cls.preset(spec)
        p = Path(spec)
        if p.suffix == ".toml" or p.exists():
            return cls.load(p)
        raise ConfigError(
            f"expected a spacecraft preset ({', '.join(PRESETS)}) or a .toml file, "
            f"got {str(spec)!r}"
        )

    @property
    def wheel_count(self) -> int:
        """Number of wheels N."""
        return len(self.wheels)

    def with_changes(self, **changes: Any) -> SpacecraftConfig:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    # -- TOML --------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The TOML document as nested dicts and lists."""
        doc: dict[str, Any] = {
            "spacecraft": {"inertia": [list(r) for r in self.inertia], "sign_eps": self.sign_eps},
            "wheels": [
                {
                    f.name: (list(getattr(w, f.name)) if f.name == "axis" else getattr(w, f.name))
                    for f in fields(WheelConfig)
                }
                for w in self.wheels
            ],
            "sensors": {
                f.name: (
                    list(getattr(self.sensors, f.name))
                    if f.name == "gyro_bias"
                    else getattr(self.sensors, f.name)
                )
                for f in fields(SensorConfig)
            },
        }
        if self.detector:
            doc["detector"] = dict(self.detector)
        if self.diagnoser:
            doc["diagnoser"] = dict(self.diagnoser)
        return doc

    def to_toml(self) -> str:
        """The configuration as TOML text (floats round-trip exactly)."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def save(self, path: str | Path) -> None:
        """Writes the TOML file."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> SpacecraftConfig:
        """Builds from a parsed TOML document; unknown keys are errors."""
        _check_keys(doc, {"spacecraft", "wheels", "sensors", "detector", "diagnoser"}, "")
        sc = doc.get("spacecraft", {})
        _check_table(sc, "spacecraft")
        _check_keys(sc, {"inertia", "sign_eps"}, "spacecraft.")
        kwargs: dict[str, Any] = {}
        if "inertia" in sc:
            kwargs["inertia"] = _matrix3(sc["inertia"], "spacecraft.inertia")
        if "sign_eps" in sc:
            kwargs["sign_eps"] = _number(sc["sign_eps"], "spacecraft.sign_eps")
        if "wheels" in doc:
            wl = doc["wheels"]
            if not isinstance(wl, list) or not all(isinstance(w, dict) for w in wl):
                raise ConfigError("wheels: expected an array of tables ([[wheels]])")
            wheels = []
            names = {f.name for f in fields(WheelConfig)}
            for i, w in enumerate(wl, start=1):
                key = f"wheels[{i}]"
                _check_keys(w, names, key + ".")
                if "axis" not in w:
                    raise ConfigError(f"{key}.axis: missing (every wheel needs its spin axis)")
                args = {k: _number(v, f"{key}.{k}") for k, v in w.items() if k != "axis"}
                wheels.append(WheelConfig(axis=_vector3(w["axis"], f"{key}.axis"), **args))
            kwargs["wheels"] = tuple(wheels)
        if "sensors" in doc:
            s = doc["sensors"]
            _check_table(s, "sensors")
            _check_keys(s, {f.name for f in fields(SensorConfig)}, "sensors.")
            sargs = {k: _number(v, f"sensors.{k}") for k, v in s.items() if k != "gyro_bias"}
            if "gyro_bias" in s:
                sargs["gyro_bias"] = _vector3(s["gyro_bias"], "sensors.gyro_bias")
            kwargs["sensors"] = SensorConfig(**sargs)
        from .estimators import DETECTOR_KEYS, DIAGNOSER_KEYS

        for table, allowed in (("detector", DETECTOR_KEYS), ("diagnoser", DIAGNOSER_KEYS)):
            if table in doc:
                _check_table(doc[table], table)
                _check_keys(doc[table], set(allowed), table + ".")
                kwargs[table] = {
                    k: (
                        v
                        if isinstance(v, int) and not isinstance(v, bool)
                        else _number(v, f"{table}.{k}")
                    )
                    for k, v in doc[table].items()
                }
        return cls(**kwargs)

    @classmethod
    def from_toml(cls, text: str, source: str = "<string>") -> SpacecraftConfig:
        """Parses TOML text."""
        return cls.from_dict(parse_toml(text, source))

    @classmethod
    def load(cls, path: str | Path) -> SpacecraftConfig:
        """Reads a TOML file."""
        return cls.from_dict(read_toml(path))

    # -- core ----------------------------------------------------------------
    def to_core(self) -> _core.Spacecraft:
        """The validated Rust spacecraft object."""
        w = self.wheels

        def col(name: str) -> np.ndarray:
            return np.array([getattr(x, name) for x in w], dtype=float)

        return _core.Spacecraft(
            np.array(self.inertia, dtype=float),
            np.array([x.axis for x in w], dtype=float),
            col("inertia"),
            col("motor_constant"),
            col("max_current"),
            col("max_speed"),
            col("viscous"),
            col("coulomb"),
            col("stribeck"),
            col("stribeck_speed"),
            sign_eps=self.sign_eps,
        )


# -- TOML files ------------------------------------------------------------------


def parse_toml(text: str, source: str, error: type[MemmaeError] = ConfigError) -> dict[str, Any]:
    """TOML text as a dict; malformed TOML raises ``error`` naming ``source``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{source}: malformed TOML: {e}") from None


def read_toml(path: str | Path, error: type[MemmaeError] = ConfigError) -> dict[str, Any]:
    """A TOML file (spacecraft, column mapping, scenario) as a dict; a file
    that cannot be read or parsed raises ``error`` naming it."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise error(f"{p}: cannot read: {e.strerror}") from None
    return parse_toml(text, str(p), error)


# -- documentation of every key ------------------------------------------------

#: Every physical key of the spacecraft TOML: ``(table, key, unit, meaning,
#: accepted range)``; the ranges are the core's checks. The screening keys
#: of ``[sensors]`` and the ``[detector]`` / ``[diagnoser]`` tuning come
#: from the core's option table (``memmae.estimators.OPTIONS``).
KEYS: tuple[tuple[str, str, str, str, str], ...] = (
    (
        "spacecraft",
        "inertia",
        "kg m^2",
        "inertia of the whole spacecraft, wheels included, in body axes",
        "symmetric, positive definite, principal moments in [1e-5, 1e9]",
    ),
    (
        "spacecraft",
        "sign_eps",
        "rad/s",
        "width of the smooth sign tanh(w / sign_eps) in the friction model",
        "[1e-6, 100]",
    ),
    ("wheels", "axis", "-", "spin axis in body axes", "unit vector"),
    ("wheels", "inertia", "kg m^2", "rotor inertia about the spin axis", "[1e-7, 10]"),
    ("wheels", "motor_constant", "N m/A", "motor torque constant K", "[1e-5, 10]"),
    (
        "wheels",
        "max_current",
        "A",
        "largest motor current; the torque limit is motor_constant * max_current",
        "[1e-3, 1000]",
    ),
    ("wheels", "max_speed", "rad/s", "largest wheel speed", "[1, 10000]"),
    ("wheels", "viscous", "N m s/rad", "viscous friction coefficient b", "[0, 0.1]"),
    ("wheels", "coulomb", "N m", "Coulomb friction torque c", "[0, 10]"),
    ("wheels", "stribeck", "N m", "extra static friction at rest (Stribeck)", "[0, 10]"),
    (
        "wheels",
        "stribeck_speed",
        "rad/s",
        "speed over which the Stribeck term decays",
        "[1e-3, 10000]",
    ),
    ("sensors", "dt", "s", "sample time of the telemetry and of the estimators", "[1e-4, 100]"),
    ("sensors", "gyro_noise", "rad/s", "gyro white-noise standard deviation per sample", "(0, 1]"),
    ("sensors", "gyro_bias", "rad/s", "constant gyro bias per axis", "[-1, 1]"),
    (
        "sensors",
        "wheel_speed_noise",
        "rad/s",
        "tachometer noise standard deviation per sample",
        "(0, 100]",
    ),
    ("sensors", "attitude_noise", "rad", "attitude sensor noise (simulator only)", "[0, 1]"),
)


def _inline(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_inline(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)  # shortest text that reads back to the same float
    import tomli_w

    return tomli_w.dumps({"v": v}).strip()[4:]


def _toml_value(key: str, value: Any) -> str:
    return f"{key} = {_inline(value)}"


def _comment(unit: str, meaning: str, accepted: str) -> str:
    import textwrap

    unit = "" if unit in ("-", "") else f" [{unit}]"
    text = (
        f"{meaning}{unit}; {accepted}"
        if accepted.startswith("used by")
        else (f"{meaning}{unit}; accepted: {accepted}")
    )
    return "\n".join(textwrap.wrap(text, 78, initial_indent="# ", subsequent_indent="#   "))


def template(spacecraft: SpacecraftConfig | str = "reference") -> str:
    """A commented spacecraft TOML (``memmae config template``): every key
    with its unit, meaning, accepted range and the preset's value, and the
    estimator tuning commented out at its defaults. Reading it back gives
    the preset exactly."""
    from .estimators import OPTIONS

    name = spacecraft if isinstance(spacecraft, str) else "custom"
    sc = SpacecraftConfig.resolve(spacecraft)
    doc = sc.to_dict()
    keys = {(t, k): (u, m, r) for t, k, u, m, r in KEYS}
    out = [
        f"# memmae spacecraft configuration, from the {name} preset.",
        "# SI units; wheels in order (the first [[wheels]] table is RW1). Every key",
        "# is optional and defaults to the reference spacecraft's value; a file",
        "# without [[wheels]] gets the reference triad along x, y, z.",
        "",
        "[spacecraft]",
    ]

    def table(name: str, values: dict[str, Any]) -> None:
        for k, v in values.items():
            if (name, k) in keys:
                out.append(_comment(*keys[(name, k)]))
            else:
                o = next(o for o in OPTIONS if o["key"] == k and o["table"] == name)
                out.append(_comment(o["unit"], o["doc"], "used by the estimators' screen"))
            out.append(_toml_value(k, v))

    table("spacecraft", doc["spacecraft"])
    for i, w in enumerate(doc["wheels"], start=1):
        out += ["", f"[[wheels]]  # RW{i}"]
        table("wheels", w)
    out += ["", "[sensors]"]
    table("sensors", doc["sensors"])
    for name in ("detector", "diagnoser"):
        out += ["", f"[{name}]  # estimator tuning; uncomment a key to change it"]
        for o in OPTIONS:
            if o["table"] != name:
                continue
            out.append(_comment(o["unit"], o["doc"], "used by " + ", ".join(o["methods"])))
            value = doc.get(name, {}).get(o["key"], o["default"])
            line = _toml_value(o["key"], value)
            out.append(line if o["key"] in doc.get(name, {}) else f"# {line}")
    return "\n".join(out) + "\n"


# -- validation helpers ------------------------------------------------------


def _check_table(value: Any, key: str) -> None:
    if not isinstance(value, dict):
        raise ConfigError(f"{key}: expected a table")


def _check_keys(table: dict[str, Any], allowed: set[str], prefix: str) -> None:
    for k in table:
        if k not in allowed:
            raise ConfigError(
                f"{prefix}{k}: unknown key (expected one of {', '.join(sorted(allowed))})"
            )


def _number(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{key}: expected a number, got {type(v).__name__}")
    x = float(v)
    if not math.isfinite(x):
        raise ConfigError(f"{key}: must be finite, got {v}")
    return x


def _vector3(v: Any, key: str) -> tuple[float, float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(f"{key}: expected 3 numbers")
    a, b, c = (_number(x, f"{key}[{i}]") for i, x in enumerate(v))
    return (a, b, c)


def _matrix3(v: Any, key: str) -> tuple[tuple[float, float, float], ...]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(f"{key}: expected a 3x3 matrix (3 rows of 3 numbers)")
    return tuple(_vector3(r, f"{key}[{i}]") for i, r in enumerate(v))


def _validate(c: SpacecraftConfig) -> None:
    """Shapes and types here (the TOML keys); every physical range is the
    core's own check (``_core.Spacecraft``, ``_core.validate_sensors``)."""
    _matrix3(c.inertia, "spacecraft.inertia")
    _number(c.sign_eps, "spacecraft.sign_eps")
    n = len(c.wheels)
    if not 3 <= n <= 8:
        raise ConfigError(f"wheels: memmae supports 3 to 8 wheels, got {n}")
    for i, w in enumerate(c.wheels, start=1):
        _vector3(w.axis, f"wheels[{i}].axis")
        for f in fields(WheelConfig):
            if f.name != "axis":
                _number(getattr(w, f.name), f"wheels[{i}].{f.name}")
    s = c.sensors
    for f in fields(SensorConfig):
        if f.name != "gyro_bias":
            _number(getattr(s, f.name), f"sensors.{f.name}")
    bias = _vector3(s.gyro_bias, "sensors.gyro_bias")
    _core.validate_sensors(s.dt, s.gyro_noise, bias, s.wheel_speed_noise, s.attitude_noise)
    c.to_core()
