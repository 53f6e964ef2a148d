"""``memmae reproduce fdir``: pointing with and without recovery after a
wheel fault (detect, isolate, recover).

Three cases, each flown healthy (the same scenario without the fault), with
the fault and FDIR in the loop (MEMMAE and the core's recovery step), and
with the fault and no recovery:

- ``pyramid_dead``: 4-wheel pyramid, the paper's slew to [60, 40, 80] deg,
  RW1 dead from 8 s;
- ``gain``: 4-wheel pyramid, the sinusoidal reference, RW2's motor
  constant dropping to 0.3 of nominal at 20 s;
- ``viscous``: the 3-wheel reference spacecraft, the slew, RW1's viscous
  friction 4e-6 -> 4e-4 N m s/rad from 5 s.

``DIR/fdir/metrics.json``: per case the objects ``healthy``, ``with_fdir``,
``without_fdir``, each with ``settle_time`` (s from the start of the
maneuver until the pointing error stays within 0.5 deg; null if never),
``peak_error_deg`` and ``rms_error_deg`` (from the fault's onset to the
end, the same window for ``healthy``), ``peak_wheel_rpm``; and
``reconfigurations`` (time, wheel, action) of the FDIR run. Figures:
``DIR/fdir/<case>.png`` (pointing error and wheel torques, the
reconfiguration instants marked).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .config import SpacecraftConfig
from .scenarios import FaultSpec, Maneuver, Scenario
from .simulation import SimRun, simulate

__all__ = ["CASES", "reproduce_fdir"]

#: Pointing error (deg) the settle time is measured to.
SETTLE_DEG = 0.5
#: Length of every case, s.
DURATION = 120.0

#: name -> (spacecraft preset, maneuver, fault)
CASES: dict[str, tuple[str, Maneuver, FaultSpec]] = {
    "pyramid_dead": ("pyramid4", Maneuver.target(60.0, 40.0, 80.0), FaultSpec(1, "dead", 8.0)),
    "gain": ("pyramid4", Maneuver(), FaultSpec(2, "gain", 20.0, None, 0.3)),
    "viscous": (
        "reference",
        Maneuver.target(60.0, 40.0, 80.0),
        FaultSpec(1, "viscous", 5.0, None, 4e-4),
    ),
}


def pointing_error_deg(run: SimRun, maneuver: Maneuver) -> np.ndarray:
    """Angle between the true and the reference attitude at every sample."""
    if maneuver.kind == "target":
        return _core.angle_between_deg(run.q_true, _core.quat_from_euler_deg(*maneuver.euler_deg))
    out = np.empty(len(run.t))
    for k, t in enumerate(run.t):
        e = [
            a * math.sin(2 * math.pi * t / p)
            for a, p in zip(maneuver.amplitude_deg, maneuver.period, strict=False)
        ]
        out[k] = _core.angle_between_deg(run.q_true[k : k + 1], _core.quat_from_euler_deg(*e))[0]
    return out


def _metrics(run: SimRun, err: np.ndarray, onset: float) -> dict[str, Any]:
    outside = np.flatnonzero(err > SETTLE_DEG)
    if not len(outside):
        settle: float | None = 0.0
    elif outside[-1] + 1 < len(run.t):
        settle = float(run.t[outside[-1] + 1])
    else:
        settle = None
    window = run.t >= onset - 1e-9
    return {
        "settle_time": settle,
        "peak_error_deg": float(err[window].max()),
        "rms_error_deg": float(np.sqrt(np.mean(err[window] ** 2))),
        "peak_wheel_rpm": float(np.abs(run.wheel_speed_true).max() * 30.0 / math.pi),
    }


def reproduce_fdir(seed: int = 0, out: Path | None = None, figures: bool = True) -> dict[str, Any]:
    """Runs the three cases; writes ``out/fdir/`` if ``out`` is given."""
    metrics: dict[str, Any] = {"scenario": "fdir", "seed": seed, "settle_deg": SETTLE_DEG}
    d = None
    if out is not None:
        d = Path(out) / "fdir"
        d.mkdir(parents=True, exist_ok=True)
    fig_paths: list[str] = []
    for name, (preset, maneuver, fault) in CASES.items():
        sc = SpacecraftConfig.preset(preset)
        healthy = simulate(Scenario(name, maneuver, (), DURATION), sc, seed=seed)
        faulty = Scenario(name, maneuver, (fault,), DURATION)
        with_fdir = simulate(faulty, sc, seed=seed, fdir=True)
        without = simulate(faulty, sc, seed=seed)
        runs = {"healthy": healthy, "with_fdir": with_fdir, "without_fdir": without}
        errors = {k: pointing_error_deg(r, maneuver) for k, r in runs.items()}
        case: dict[str, Any] = {k: _metrics(r, errors[k], fault.onset) for k, r in runs.items()}
        case["reconfigurations"] = [
            {"t": t, "wheel": w, "action": a} for t, w, a in with_fdir.reconfigurations()
        ]
        case["fault"] = {"wheel": fault.wheel, "kind": fault.kind, "onset": fault.onset}
        metrics[name] = case
        if d is not None and figures:
            from .plots import plot_fdir

            fig_paths.append(plot_fdir(name, runs, errors, case, d / f"{name}.png").name)
    metrics["figures"] = fig_paths
    if d is not None:
        (d / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    return metrics
