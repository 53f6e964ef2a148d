"""Closed-loop simulation from Python: a streaming :class:`Simulator` and
:func:`simulate` for whole scenarios, with telemetry and truth tables in the
formats that ``memmae diagnose`` reads (the telemetry-format docs).

``Simulator.step()`` and ``Simulator.run()`` call the same Rust loop, so a
scenario stepped sample by sample gives the same bytes as one batch run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import _core
from .config import SpacecraftConfig
from .errors import InputError
from .scenarios import FaultSpec, Maneuver, Scenario
from .telemetry import csv_times

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SimRun", "Simulator", "simulate"]

#: Default controller bandwidth (rad/s) and damping ratio (the method docs: Attitude control).
DEFAULT_BANDWIDTH = 0.4
DEFAULT_DAMPING = 1.0


class Simulator:
    """Spacecraft, wheels, sensors, faults and attitude controller in one loop.

    Each :meth:`step` measures at the current time, computes the controller's
    wheel torque command (or uses ``cmd``), and integrates the plant over one
    sample with the command held.

    ``fdir=True`` closes the FDIR loop: MEMMAE (on the plant's own model and
    sensors) watches every sample and the core's recovery step shapes the
    controller's torque allocation from the next sample on (a wheel decided
    dead is taken out, a weak one is weighted, friction and bias are fed
    forward; see the design notes, "Recovery after isolation"). The run's
    ``action`` array (n, N) holds each wheel's action code (0 nominal, 1
    excluded, 2 weighted, 3 friction fed forward, 4 bias fed forward) and
    ``reconfigured`` (n,) the samples where it changed.

    Args:
        spacecraft: the spacecraft flown (default: the reference microsatellite).
        maneuver: a :class:`~memmae.scenarios.Maneuver`, or several in time
            order (each takes over at its ``start``, s).
        faults: the faults to inject (wheels 1-based).
        seed: seed of the sensor noise and disturbances.
        plant_dt: integration step of the plant, s (sub-steps of
            ``sensors.dt``), where some wheel's friction is not smooth over
            the sample.
        smooth_dt: integration step on the samples where every wheel's
            friction is smooth, s (at least ``plant_dt``, sub-steps of
            ``sensors.dt``; ``plant_dt`` integrates every sample in steps of
            ``plant_dt``): no fault starts or ends inside the sample, and
            every wheel stays beyond 20 smooth-sign widths of rest or, nearer
            rest, moves by less than one width with friction's pole slow for
            the step (the method docs, Plant).
        disturbances: gravity gradient, aerodynamic, solar and magnetic torques on.
        bandwidth: attitude controller bandwidth, rad/s.
        damping: attitude controller damping ratio.
        fdir: MEMMAE and the recovery step in the loop.
    """

    def __init__(
        self,
        spacecraft: SpacecraftConfig | None = None,
        maneuver: Maneuver | tuple[Maneuver, ...] | list[Maneuver] | None = None,
        faults: tuple[FaultSpec, ...] | list[FaultSpec] = (),
        *,
        seed: int = 0,
        plant_dt: float = 0.01,
        smooth_dt: float = _core.SMOOTH_DT,
        disturbances: bool = True,
        bandwidth: float = DEFAULT_BANDWIDTH,
        damping: float = DEFAULT_DAMPING,
        fdir: bool = False,
    ) -> None:
        self.spacecraft = spacecraft or SpacecraftConfig.reference()
        maneuvers = (
            tuple(maneuver) if isinstance(maneuver, (tuple, list)) else (maneuver or Maneuver(),)
        )
        if not maneuvers:
            raise InputError("maneuver: expected at least one maneuver")
        self.maneuver, self.later = maneuvers[0], maneuvers[1:]
        self.faults = tuple(faults)
        n = self.spacecraft.wheel_count
        for f in self.faults:
            if f.wheel > n:
                raise InputError(
                    f"fault.wheel: wheel {f.wheel} does not exist (the spacecraft has {n})"
                )
        if not isinstance(seed, int) or seed < 0:
            raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
        s = self.spacecraft.sensors
        on = bool(disturbances)
        self._core = _core.Simulator(
            self.spacecraft.to_core(),
            maneuver=self.maneuver.to_core(),
            faults=[f.to_core() for f in self.faults],
            seed=seed,
            plant_dt=plant_dt,
            smooth_dt=smooth_dt,
            dt=s.dt,
            gyro_noise=s.gyro_noise,
            gyro_bias=list(s.gyro_bias),
            wheel_speed_noise=s.wheel_speed_noise,
            attitude_noise=s.attitude_noise,
            disturbances=[on, on, on, on],
            bandwidth=bandwidth,
            damping=damping,
            fdir=bool(fdir),
            schedule=[(m.start, *m.to_core()) for m in self.later],
        )

    @property
    def t(self) -> float:
        """Time of the next sample, s."""
        return self._core.t

    def step(self, cmd: np.ndarray | None = None) -> _core.SimSample:
        """One sample; ``cmd`` (N torques, N m) overrides the controller."""
        if cmd is not None:
            cmd = np.ascontiguousarray(cmd, dtype=float)
        return self._core.step(cmd)

    def run(self, samples: int) -> SimRun:
        """``samples`` more samples in Rust (GIL released)."""
        if samples < 0:
            raise InputError(f"samples: must be non-negative, got {samples}")
        return SimRun(self._core.run(int(samples)), self.spacecraft)


def sample_count(duration: float, dt: float) -> int:
    """Samples in ``[0, duration]`` at sample time ``dt`` (both ends included)."""
    if not (math.isfinite(duration) and duration >= 0):
        raise InputError(f"duration: must be a non-negative number of seconds, got {duration}")
    return int(math.floor(duration / dt + 1e-9)) + 1


#: Names of the FDIR loop's action codes (``truth.csv`` ``rwI_action``).
ACTIONS = ("nominal", "excluded", "weighted", "friction", "bias")


def simulate(
    scenario: Scenario,
    spacecraft: SpacecraftConfig | None = None,
    *,
    seed: int = 0,
    duration: float | None = None,
    disturbances: bool = True,
    fdir: bool = False,
) -> SimRun:
    """Simulates a whole scenario.

    Args:
        scenario: a built-in (:func:`~memmae.scenarios.get_scenario`) or
            your own (:meth:`~memmae.scenarios.Scenario.load`).
        spacecraft: the spacecraft flown (default: the scenario's, else the
            reference microsatellite).
        seed: seed of the sensor noise and disturbances; the same seed
            gives the same bytes.
        duration: simulated time, s (default: the scenario's).
        disturbances: gravity gradient, aerodynamic, solar and magnetic torques.
        fdir: closes the FDIR loop (see :class:`Simulator`).
    """
    if spacecraft is None and scenario.spacecraft is not None:
        spacecraft = SpacecraftConfig.resolve(scenario.spacecraft)
    sim = Simulator(
        spacecraft,
        scenario.maneuvers,
        scenario.faults,
        seed=seed,
        disturbances=disturbances,
        fdir=fdir,
    )
    d = scenario.duration if duration is None else duration
    return sim.run(sample_count(d, sim.spacecraft.sensors.dt))


@dataclass
class SimRun:
    """Arrays of a simulated run (rows are samples), read as attributes.

    Attributes:
        t: sample times (n,), s.
        gyro: measured body rate (n, 3), rad/s.
        attitude: star-tracker quaternion (n, 4), vector part first.
        wheel_speed: tachometer speeds (n, N), rad/s.
        cmd: torque commands (n, N), N m, each held over the next sample.
        q_true: true attitude (n, 4).
        w_true: true body rate (n, 3), rad/s.
        wheel_speed_true: true wheel speeds (n, N), rad/s.
        faulty: whether a fault acts on each wheel (n, N), bool.
        action: with FDIR, each wheel's recovery action code (n, N).
        reconfigured: with FDIR, the samples where an action changed (n,).
    """

    arrays: dict[str, np.ndarray]
    spacecraft: SpacecraftConfig

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def wheel_count(self) -> int:
        """N."""
        return self.spacecraft.wheel_count

    def telemetry_frame(self) -> pd.DataFrame:
        """What the sensors measured and the controller commanded (the telemetry-format docs)."""
        import pandas as pd

        a, n = self.arrays, self.wheel_count
        cols: dict[str, np.ndarray] = {"t": csv_times(a["t"])}
        for i, c in enumerate(("wx", "wy", "wz")):
            cols[c] = a["gyro"][:, i]
        for i in range(4):
            cols[f"q{i + 1}"] = a["attitude"][:, i]
        for i in range(n):
            cols[f"rw{i + 1}_speed"] = a["wheel_speed"][:, i]
        for i in range(n):
            cols[f"rw{i + 1}_cmd"] = a["cmd"][:, i]
        return pd.DataFrame(cols)

    def truth_frame(self) -> pd.DataFrame:
        """The true state (``rwI_faulty`` as 0/1)."""
        import pandas as pd

        a, n = self.arrays, self.wheel_count
        cols: dict[str, np.ndarray] = {"t": csv_times(a["t"])}
        for i in range(4):
            cols[f"q{i + 1}"] = a["q_true"][:, i]
        for i, c in enumerate(("wx", "wy", "wz")):
            cols[c] = a["w_true"][:, i]
        for i in range(n):
            cols[f"rw{i + 1}_speed"] = a["wheel_speed_true"][:, i]
        for i in range(n):
            cols[f"rw{i + 1}_faulty"] = a["faulty"][:, i].astype(np.int8)
        if a["reconfigured"].any():
            for i in range(n):
                cols[f"rw{i + 1}_action"] = np.array(ACTIONS)[a["action"][:, i]]
        return pd.DataFrame(cols)

    def reconfigurations(self) -> list[tuple[float, int, str]]:
        """When the FDIR loop changed a wheel's action: ``(t, wheel, action)``
        (wheels 1-based; the action acts from the next sample)."""
        a = self.arrays
        out = []
        prev = np.zeros(self.wheel_count, dtype=np.int8)
        for k in np.flatnonzero(a["reconfigured"]):
            now = a["action"][k]
            for i in np.flatnonzero(now != prev):
                out.append((float(a["t"][k]), int(i) + 1, ACTIONS[int(now[i])]))
            prev = now
        return out

    def write(self, out: str | Path, inputs: tuple[Path | None, ...] = ()) -> list[Path]:
        """Writes ``telemetry.csv``, ``truth.csv`` and ``spacecraft.toml``,
        all or none, never over one of ``inputs``."""
        return write_outputs(
            out, self.telemetry_frame(), self.truth_frame(), self.spacecraft, inputs
        )


def write_outputs(
    out: str | Path,
    telemetry: pd.DataFrame,
    truth: pd.DataFrame,
    spacecraft: SpacecraftConfig,
    inputs: tuple[Path | None, ...] = (),
) -> list[Path]:
    """``telemetry.csv``, ``truth.csv`` and ``spacecraft.toml`` of a
    simulation (either engine) into ``out``, all or none, never over one of
    ``inputs``."""
    from .outputs import OutputSet

    with OutputSet(out, ("telemetry.csv", "truth.csv", "spacecraft.toml"), inputs) as f:
        # pandas writes the shortest repr that reads back as the same float.
        telemetry.to_csv(f.path("telemetry.csv"), index=False)
        truth.to_csv(f.path("truth.csv"), index=False)
        spacecraft.save(f.path("spacecraft.toml"))
        return f.commit()
