"""Building estimators from a spacecraft configuration.

``Memmae(config, **options)`` and ``Emmae(config, full=False, **options)``
(the Rust classes, both a ``memmae._core.Diagnoser``) take their sample time
and sensor noise from ``config.sensors`` and apply the ``[detector]`` and
``[diagnoser]`` tables of the configuration; keyword options take
precedence. The options, their units and defaults are the core's
(:data:`OPTIONS`, from ``memmae._core.OPTIONS``); nothing here restates
them. :func:`make_estimator` is the one place that maps a method name to an
estimator.
"""

from __future__ import annotations

from typing import Any

from . import _core
from ._core import Emmae, Memmae, detection_sweep
from .config import SpacecraftConfig
from .errors import ConfigError

__all__ = [
    "CAUSES",
    "CAUSE_LETTERS",
    "CAUSE_OF_KIND",
    "CAUSE_UNITS",
    "DETECTOR_KEYS",
    "DIAGNOSER_KEYS",
    "METHODS",
    "OPTIONS",
    "detection_sweep",
    "has_option",
    "make_estimator",
    "names_causes",
]

#: The core's tuning options: ``key``, ``table``, ``methods``, ``default``, ``unit``, ``doc``.
OPTIONS: list[dict[str, Any]] = list(_core.OPTIONS)
#: The core's cause table: ``letter``, ``unit``, ``meaning``, domain, tuning defaults.
CAUSES: list[dict[str, Any]] = list(_core.CAUSES)
#: The causes' letters in bank order (``K``, ``b``, ``c``, ``bias``).
CAUSE_LETTERS: tuple[str, ...] = tuple(c["letter"] for c in CAUSES)
#: Unit of each cause's reported estimate.
CAUSE_UNITS: dict[str, str] = {c["letter"]: c["unit"] for c in CAUSES}
#: Fault kind to the letter of the cause that explains it (``dead`` -> ``K``).
CAUSE_OF_KIND: dict[str, str] = dict(_core.FAULT_KINDS)
#: Keys of the ``[detector]`` TOML table.
DETECTOR_KEYS = frozenset(o["key"] for o in OPTIONS if o["table"] == "detector")
#: Keys of the ``[diagnoser]`` TOML table.
DIAGNOSER_KEYS = frozenset(o["key"] for o in OPTIONS if o["table"] == "diagnoser")
#: Method names accepted everywhere (``emmae-full``: 4 N + 1 filters).
METHODS = ("memmae", "emmae", "emmae-full")


def make_estimator(config: SpacecraftConfig, method: str = "memmae", **overrides: Any) -> Any:
    """A ``Memmae`` or ``Emmae`` for ``config``.

    Args:
        config: the spacecraft (its sensors and tuning tables apply).
        method: ``memmae``, ``emmae`` or ``emmae-full``.
        **overrides: tuning options by name (units and defaults in
            :data:`OPTIONS`); those the method does not use are dropped, so
            one set of overrides can serve every method.
    """
    if method not in METHODS:
        raise ConfigError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    used = {o["key"] for o in OPTIONS if _family(method) in o["methods"]}
    unknown = set(overrides) - {o["key"] for o in OPTIONS}
    if unknown:
        raise ConfigError(f"{sorted(unknown)[0]}: unknown option")
    options = {k: v for k, v in overrides.items() if k in used}
    if method == "memmae":
        return Memmae(config, **options)
    return Emmae(config, full=method == "emmae-full", **options)


def _family(method: str) -> str:
    return "memmae" if method == "memmae" else "emmae"


def has_option(method: str, key: str) -> bool:
    """Whether ``method`` takes the tuning option ``key`` (for example the
    false-alarm setting that a ROC sweeps)."""
    return any(o["key"] == key and _family(method) in o["methods"] for o in OPTIONS)


def names_causes(method: str) -> bool:
    """Whether ``method`` decides causes (MEMMAE's step 2, full EMMAE)."""
    return method in ("memmae", "emmae-full")
