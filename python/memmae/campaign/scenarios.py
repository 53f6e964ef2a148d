"""The randomized scenarios of a campaign: one :class:`RunSpec` per run,
drawn from ``numpy.random.default_rng([campaign_seed, index])`` only, so a
run never depends on workers, chunking or interruptions."""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from ..config import SpacecraftConfig, WheelConfig
from ..scenarios import FAULT_KINDS, FaultSpec, Maneuver, Scenario

__all__ = [
    "DURATION",
    "FRICTION_ERROR",
    "LONG_DURATION",
    "LONG_SHARE",
    "RunSpec",
    "generate",
]

#: Length of a run with faults, s.
DURATION = 120.0
#: Length of a long healthy run, s, and the share of runs that are one.
LONG_DURATION = 7200.0
LONG_SHARE = 0.15
#: Largest relative friction-model error drawn (the plant's friction is the
#: model's times ``1 + delta``, ``|delta| <= FRICTION_ERROR``).
FRICTION_ERROR = 0.5


@dataclass(frozen=True)
class RunSpec:
    """One randomized scenario and the estimator's mismatched model."""

    index: int
    sim_seed: int
    preset: str
    scenario: Scenario
    inertia_scale: tuple[float, float, float]
    friction_error: tuple[float, ...]
    gyro_bias: tuple[float, float, float]

    def plant(self) -> SpacecraftConfig:
        """The simulated spacecraft (the preset itself)."""
        return SpacecraftConfig.preset(self.preset)

    def model(self, plant: SpacecraftConfig | None = None) -> SpacecraftConfig:
        """The configuration handed to the estimator: inertia, friction and
        gyro bias off from the plant's (the plant's friction is the model's
        times ``1 + friction_error``); ``plant``: :meth:`plant`'s result,
        if already built."""
        cfg = self.plant() if plant is None else plant
        j = np.array(cfg.inertia) * np.diag(self.inertia_scale)
        wheels = tuple(
            dataclasses.replace(
                w,
                viscous=w.viscous / (1 + d),
                coulomb=w.coulomb / (1 + d),
                stribeck=w.stribeck / (1 + d),
            )
            for w, d in zip(cfg.wheels, self.friction_error, strict=False)
        )
        sensors = dataclasses.replace(cfg.sensors, gyro_bias=self.gyro_bias)
        return cfg.with_changes(inertia=tuple(map(tuple, j)), wheels=wheels, sensors=sensors)


@functools.cache
def _nominal_wheel(preset: str) -> WheelConfig:
    """The first wheel of spacecraft ``preset`` (the faults' nominal
    values; built once per process, not per run)."""
    return SpacecraftConfig.preset(preset).wheels[0]


def generate(campaign_seed: int, index: int) -> RunSpec:
    """The scenario of run ``index`` (deterministic in ``(campaign_seed, index)``)."""
    rng = np.random.default_rng([campaign_seed, index])
    preset = "reference" if rng.random() < 0.6 else "pyramid4"
    n = 3 if preset == "reference" else 4
    kind = rng.choice(["slew", "pointing", "sinusoidal"], p=[0.2, 0.2, 0.6])
    if kind == "sinusoidal":
        maneuver = Maneuver(
            amplitude_deg=tuple(float(v) for v in rng.uniform(5, 30, 3)),
            period=tuple(float(v) for v in rng.uniform(20, 80, 3)),
        )
    else:
        lim = (90.0, 60.0, 180.0) if kind == "slew" else (45.0, 45.0, 90.0)
        maneuver = Maneuver.target(*(float(rng.uniform(-m, m)) for m in lim))
    long = bool(rng.random() < LONG_SHARE)
    duration = LONG_DURATION if long else DURATION
    n_faults = 0 if long else int(rng.choice([0, 1, 2], p=[0.15, 0.55, 0.3]))
    wheels = rng.choice(np.arange(1, n + 1), size=n_faults, replace=False)
    nominal = _nominal_wheel(preset)
    faults: list[FaultSpec] = []
    for w in sorted(int(x) for x in wheels):
        fk = str(rng.choice(list(FAULT_KINDS)))
        magnitude = {
            "dead": 0.0,
            "gain": float(rng.uniform(0.0, 0.7)),
            "viscous": nominal.viscous * float(rng.uniform(10, 200)),
            "coulomb": nominal.coulomb * float(rng.uniform(3, 20)),
            "bias": float(rng.uniform(0.005, 0.05) * rng.choice([-1.0, 1.0])),
        }[fk]
        onset = round(float(rng.uniform(10, DURATION - 40)), 1)
        shape = str(rng.choice(["persistent", "window", "intermittent"], p=[0.35, 0.45, 0.2]))
        if shape == "persistent":  # lasts to the end of the run
            faults.append(FaultSpec(w, fk, onset, None, magnitude))
            continue
        length = round(float(rng.uniform(10, 30)), 1)
        end = min(onset + length, DURATION - 5)
        faults.append(FaultSpec(w, fk, onset, end, magnitude))
        if shape == "intermittent" and end + 12 < DURATION - 5:  # once more
            again = round(end + float(rng.uniform(5, 10)), 1)
            faults.append(FaultSpec(w, fk, again, min(again + length, DURATION - 2), magnitude))
    return RunSpec(
        index=index,
        sim_seed=int(rng.integers(0, 2**31)),
        preset=preset,
        scenario=Scenario(f"run{index}", maneuver, tuple(faults), duration),
        inertia_scale=tuple(float(v) for v in rng.uniform(0.9, 1.1, 3)),
        friction_error=tuple(float(v) for v in rng.uniform(-FRICTION_ERROR, FRICTION_ERROR, n)),
        gyro_bias=tuple(float(v) for v in rng.uniform(-2e-5, 2e-5, 3)),
    )
