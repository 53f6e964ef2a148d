"""Diagnosing recorded telemetry: events, per-sample status, a figure and a
human summary (``memmae diagnose``).

Works on any telemetry in the SPEC 7 format with the spacecraft
configuration beside it; nothing about the truth is used.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import SpacecraftConfig
from .estimators import CAUSE_UNITS, make_estimator
from .telemetry import Telemetry

__all__ = ["Diagnosis", "StreamingDiagnoser", "describe_size", "diagnose"]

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

    def events_frame(self) -> Any:
        """``events.csv`` as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.events, columns=EVENT_COLUMNS)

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
            f"{len(tel)} samples at dt = {tel.dt:g} s, {tel.gaps} gaps "
            f"({tel.missing_samples} samples missing), {tel.nan_rows} rows with NaN "
            f"skipped by the {self.method} estimator"
        )
        return lines

    def write(self, out: str | Path) -> list[Path]:
        """``events.csv``, ``status.csv`` and ``report.png`` into ``out``."""
        from .plots import plot_diagnosis

        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        paths = [d / "events.csv", d / "status.csv", d / "report.png"]
        self.events_frame().to_csv(paths[0], index=False)
        self.status.to_csv(paths[1], index=False)
        plot_diagnosis(self, paths[2])
        return paths


def diagnose(
    telemetry: Telemetry,
    config: SpacecraftConfig,
    method: str = "memmae",
    **options: Any,
) -> Diagnosis:
    """Runs the estimator over the whole telemetry in Rust."""
    import pandas as pd

    est = make_estimator(config, method, **options)
    tel = telemetry
    r = est.run(tel.t, tel.gyro, tel.wheel_speed, tel.cmd)
    n = tel.wheel_count
    cols: dict[str, Any] = {"t": tel.t, "mode": r["mode"]}
    for i in range(n):
        cols[f"rw{i + 1}_flagged"] = r["flagged"][:, i].astype(np.int8)
    states = np.array(WHEEL_STATES)
    for i in range(n):
        cols[f"rw{i + 1}_state"] = states[r["state"][:, i]]
    for i in range(n):
        cols[f"rw{i + 1}_statistic"] = r["statistic"][:, i]
    for i in range(n):
        cols[f"rw{i + 1}_threshold"] = r["threshold"][:, i]
    for i in range(n):
        cols[f"rw{i + 1}_estimate"] = r["estimate"][:, i]
    for i in range(n):
        cols[f"rw{i + 1}_estimate_std"] = r["estimate_std"][:, i]
    events = [tuple(e) for e in r["events"]]
    k0 = tuple(w.motor_constant for w in config.wheels)
    return Diagnosis(method, events, pd.DataFrame(cols), r, tel, int(est.skipped), k0)


class StreamingDiagnoser:
    """Feed telemetry rows as they arrive (onboard-like use).

    ``feed(t, gyro, wheel_speeds, wheel_cmds)`` returns the step result of
    the underlying ``Memmae`` (or ``Emmae``); events accumulate in
    :attr:`events` exactly as :func:`diagnose` writes them.
    """

    def __init__(self, config: SpacecraftConfig, method: str = "memmae", **options: Any) -> None:
        self.method = method
        self.estimator = make_estimator(config, method, **options)
        self.events: list[tuple] = []

    def feed(self, t: float, gyro: Any, wheel_speeds: Any, wheel_cmds: Any) -> Any:
        """One row."""
        step = self.estimator.step(t, gyro, wheel_speeds, wheel_cmds)
        self.events.extend((step.t, *e) for e in step.events)
        return step
