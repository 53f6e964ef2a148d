"""Building estimators from a spacecraft configuration.

``Memmae(config, **options)`` and ``Emmae(config, **options)`` (the Rust
classes) take their sensor noise and sample time from ``config.sensors``;
:func:`make_estimator` also applies the ``[detector]`` and ``[diagnoser]``
tables of the configuration file, with keyword arguments taking precedence.

Options and defaults (see ``docs/DESIGN.md`` for why):

``[detector]`` (MEMMAE step 1): ``forgetting_factor`` 0.7, ``false_alarm``
1e-6 (per-sample false-alarm probability of the chi-square test),
``clear_level`` 0.05, ``confirm_samples`` 2, ``clear_samples`` 3,
``torque_noise`` (N m, derived from the sensors when absent), ``model_noise``
1e-3 N m.

``[diagnoser]`` (MEMMAE step 2 and EMMAE): ``probability_floor`` 1e-4,
``ambiguity_ratio`` 0.1, ``decision_probability`` 0.9 (MEMMAE),
``detection_probability`` 0.9 (EMMAE), ``body_torque_noise`` 2e-3 and
``wheel_torque_noise`` 1e-3 N m/sqrt(s), ``torque_random_walk`` 2e-2 N m/sqrt(s)
(EMMAE's delivered-torque state).
"""

from __future__ import annotations

from typing import Any

from ._core import Emmae, Memmae
from .config import SpacecraftConfig
from .errors import ConfigError

__all__ = ["DETECTOR_KEYS", "DIAGNOSER_KEYS", "METHODS", "make_estimator"]

DETECTOR_KEYS = frozenset(
    {
        "forgetting_factor",
        "false_alarm",
        "clear_level",
        "confirm_samples",
        "clear_samples",
        "torque_noise",
        "model_noise",
    }
)
DIAGNOSER_KEYS = frozenset(
    {
        "probability_floor",
        "ambiguity_ratio",
        "decision_probability",
        "detection_probability",
        "body_torque_noise",
        "wheel_torque_noise",
        "torque_random_walk",
    }
)
_MEMMAE_ONLY = DETECTOR_KEYS | {"ambiguity_ratio", "decision_probability"}
_EMMAE_ONLY = {"detection_probability", "torque_random_walk"}
METHODS = ("memmae", "emmae", "emmae-full")


def make_estimator(config: SpacecraftConfig, method: str = "memmae", **overrides: Any) -> Any:
    """A ``Memmae`` or ``Emmae`` (``emmae-full``: 4 N + 1 filters) for ``config``."""
    if method not in METHODS:
        raise ConfigError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    options: dict[str, Any] = {}
    for table, allowed in (("detector", DETECTOR_KEYS), ("diagnoser", DIAGNOSER_KEYS)):
        for key, value in getattr(config, table).items():
            if key not in allowed:
                raise ConfigError(
                    f"{table}.{key}: unknown key (expected one of {', '.join(sorted(allowed))})"
                )
            options[key] = value
    options.update(overrides)
    drop = _EMMAE_ONLY if method == "memmae" else _MEMMAE_ONLY
    options = {k: v for k, v in options.items() if k not in drop}
    if method == "memmae":
        return Memmae(config, **options)
    return Emmae(config, full=method == "emmae-full", **options)
