"""Exceptions raised by memmae.

Every error memmae raises on purpose is a :class:`MemmaeError`; those caused
by bad input are also :class:`ValueError`, so ``except ValueError`` keeps
working for callers that do not know memmae.
"""

from __future__ import annotations

__all__ = ["ConfigError", "InputError", "MemmaeError", "NumericalError", "TelemetryError"]


class MemmaeError(Exception):
    """Base class of memmae's errors."""


class ConfigError(MemmaeError, ValueError):
    """A spacecraft or estimator configuration is invalid (the message names the key)."""


class InputError(MemmaeError, ValueError):
    """An argument has the wrong shape, a non-finite value or a bad time order."""


class TelemetryError(MemmaeError, ValueError):
    """A telemetry file is malformed (the message names the row and column)."""


class NumericalError(MemmaeError, ArithmeticError):
    """A covariance lost positive definiteness or a computation diverged."""
