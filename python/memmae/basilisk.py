"""memmae inside Basilisk: a flight-software module, fault injection, and
Basilisk-made telemetry in memmae's format.

Needs Basilisk (``pip install 'memmae[basilisk]'``, package ``bsk``); it
lives in its own environment (``make basilisk`` creates ``.venv-basilisk``)
because ``bsk`` pins older pandas, matplotlib, tqdm and pillow than
memmae's development lock.

- :class:`MemmaeModule` is a Basilisk ``SysModel``: every flight-software
  step it reads the wheel speeds (``RWSpeedMsg``), the body rate
  (``NavAttMsg``) and the motor torque commands (``ArrayMotorTorqueMsg``),
  runs a memmae diagnoser's ``step``, writes Basilisk's own
  ``RWAvailabilityMsg`` (a wheel decided dead becomes unavailable, which
  Basilisk's ``rwMotorTorque`` honours) and keeps the full report
  (:attr:`MemmaeModule.reports`) and the telemetry it saw
  (:meth:`MemmaeModule.telemetry_frame`, the columns ``memmae diagnose``
  reads).
- :class:`FaultInjector` sits between the torque mapping and the wheel
  effector and applies dead, gain and bias faults to the motor torque in
  their windows; viscous and Coulomb faults change the wheel's own
  friction parameters mid-run.
- :func:`spacecraft_config` derives a memmae configuration from the
  Basilisk objects (hub inertia, spin axes, ``Js``, ``u_max``,
  ``fCoulomb``, ``cViscous``, ``fStatic`` / ``betaStatic``,
  ``Omega_max``); :func:`build` sets up a whole Basilisk flight with
  memmae in the loop.

Timing. The wheel effector reads the command message when the dynamics
integrate to the next task time, so a command written at ``t`` acts over
``[t, t + dt)``: memmae's convention. The module runs last in its task,
after the torque mapping, so the command it logs at ``t`` is the one issued
at ``t``.

Basilisk's friction law is modelled where it can be and covered by the
detector's friction allowance where it cannot. Basilisk's wheel, started
from rest with ``betaStatic = β > 0``, has friction ``fCoulomb tanh(10 Ω /
β) + cViscous Ω`` plus a Stribeck bump ``fStatic − fCoulomb`` peaking at
``Ω = β``; once the wheel decelerates or reverses it switches to
``fCoulomb sign(Ω) + cViscous Ω``, linear inside ``|Ω| < omegaLimitCycle``
(1e-4 rad/s). memmae's law is ``b W + tanh(W / W_eps) [c + d exp(−W² /
ws²)]``. So the derived configuration takes ``W_eps = β / 10`` (Basilisk's
start-up Coulomb law is memmae's smooth sign exactly), ``d = fStatic −
fCoulomb`` and ``ws = β``, and :func:`build` flies memmae's presets with
``β = 10 W_eps`` = 0.5 rad/s. What differs (the Stribeck bump's shape, the
switch to a sign law without Stribeck, the linear band) is at most ``d``
(1e-3 N m with the presets), inside the allowance ``ε (c + d)`` (1.5e-3
N m at the default ``friction_allowance`` 0.5): no detection power is
spent on it beyond the allowance memmae's own campaigns use. Flying the
presets with ``β = ws`` = 5 rad/s instead (Basilisk's start-up Coulomb
then ramps over 0.5 rad/s) raised 2 false alarms in a 1 h hold of the
pyramid, with wheels crawling at 0.2 to 0.5 rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _core
from .config import SensorConfig, SpacecraftConfig, WheelConfig
from .errors import InputError
from .estimators import make_estimator
from .scenarios import FaultSpec, Maneuver

try:
    from Basilisk.architecture import messaging, sysModel
except ImportError as e:  # pragma: no cover - exercised without Basilisk only
    raise ImportError(
        "memmae.basilisk needs Basilisk: pip install 'memmae[basilisk]' "
        "(or make basilisk, which creates .venv-basilisk)"
    ) from e

__all__ = ["FaultInjector", "Flight", "Guidance", "MemmaeModule", "build", "spacecraft_config"]

#: Basilisk's ``FSWdeviceAvailability`` codes.
AVAILABLE, UNAVAILABLE = messaging.AVAILABLE, messaging.UNAVAILABLE


def _ns(seconds: float) -> int:
    return int(round(seconds * 1e9))


def spacecraft_config(
    hub_inertia: Any,
    rws: Sequence[Any],
    sensors: SensorConfig | None = None,
) -> SpacecraftConfig:
    """A memmae configuration from a Basilisk hub inertia (3 x 3, about the
    centre of mass, kg m^2) and its ``RWConfigMsgPayload`` wheels.

    The inertia includes the wheels (their spin and transverse inertias
    about their axes); each wheel's motor constant is ``u_max`` per ampere
    (Basilisk commands torque, so ``max_current`` is 1 A and K ratios read
    as torque ratios); Basilisk's Stribeck term becomes ``stribeck =
    fStatic - fCoulomb`` over ``stribeck_speed = betaStatic``, and the
    smooth sign's width ``sign_eps = betaStatic / 10`` (the module's
    docstring says why; without Stribeck, ``betaStatic <= 0``, no Stribeck
    term and the default width 0.05 rad/s).
    """
    betas = {float(rw.betaStatic) for rw in rws if rw.betaStatic > 0}
    if len(betas) > 1:
        raise InputError(
            f"basilisk: the wheels have different betaStatic {sorted(betas)}; memmae has one "
            "sign width for all wheels"
        )
    sign_eps = betas.pop() / 10.0 if betas else 0.05
    j = np.array(hub_inertia, dtype=float).reshape(3, 3)
    wheels = []
    for rw in rws:
        a = np.array(rw.gsHat_B, dtype=float).reshape(3)
        js, jt = float(rw.Js), float(rw.Jt)
        j = j + js * np.outer(a, a) + jt * (np.eye(3) - np.outer(a, a))
        stribeck = max(float(rw.fStatic) - float(rw.fCoulomb), 0.0) if rw.betaStatic > 0 else 0.0
        wheels.append(
            WheelConfig(
                axis=(float(a[0]), float(a[1]), float(a[2])),
                inertia=js,
                motor_constant=float(rw.u_max),
                max_current=1.0,
                max_speed=float(rw.Omega_max),
                viscous=float(rw.cViscous),
                coulomb=float(rw.fCoulomb),
                stribeck=stribeck,
                stribeck_speed=float(rw.betaStatic) if rw.betaStatic > 0 else 5.0,
            )
        )
    inertia = tuple(tuple(float(x) for x in row) for row in j)
    return SpacecraftConfig(
        inertia=inertia,  # type: ignore[arg-type]
        wheels=tuple(wheels),
        sensors=sensors or SensorConfig(),
        sign_eps=sign_eps,
    )


class MemmaeModule(sysModel.SysModel):
    """A memmae diagnoser as a Basilisk flight-software module.

    Connect ``rwSpeedInMsg``, ``navAttInMsg`` and ``rwMotorTorqueInMsg``;
    ``rwAvailOutMsg`` carries the availability of each wheel (a wheel whose
    latest decision is ``K`` with a K ratio below ``dead_ratio`` is
    unavailable until it clears). ``noise`` adds seeded tachometer and gyro
    noise (standard deviations of the configuration's sensors) to what the
    diagnoser sees, as a real sensor would; Basilisk's wheel speeds are
    exact.
    """

    def __init__(
        self,
        config: SpacecraftConfig,
        method: str = "memmae",
        *,
        noise: bool = True,
        seed: int = 0,
        dead_ratio: float = 0.1,
        **options: Any,
    ) -> None:
        super().__init__()
        self.ModelTag = "memmae"
        self.config = config
        self.method = method
        self.estimator = make_estimator(config, method, **options)
        self.n = config.wheel_count
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.dead_ratio = dead_ratio
        self.rwSpeedInMsg = messaging.RWSpeedMsgReader()
        self.navAttInMsg = messaging.NavAttMsgReader()
        self.rwMotorTorqueInMsg = messaging.ArrayMotorTorqueMsgReader()
        self.rwAvailOutMsg = messaging.RWAvailabilityMsg()
        #: Per step: ``(t, wheel, event, cause, p, estimate, std)`` events.
        self.events: list[tuple[Any, ...]] = []
        #: Per step, the diagnoser's report (``memmae.Step.to_dict()``).
        self.reports: list[dict[str, Any]] = []
        self._rows: list[np.ndarray] = []
        self.available = [True] * self.n
        #: Per step, each wheel's availability after it (what was written).
        self.availability: list[list[bool]] = []

    def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802 - Basilisk's name
        for name in ("rwSpeedInMsg", "navAttInMsg", "rwMotorTorqueInMsg"):
            if not getattr(self, name).isLinked():
                self.bskLogger.bskLog(sysModel.BSK_ERROR, f"MemmaeModule.{name} is not linked")
        self._write(CurrentSimNanos)

    def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802 - Basilisk's name
        # the nearest double to the time in seconds (what a CSV of it reads back)
        t = CurrentSimNanos / 1e9
        n = self.n
        speeds = np.array(self.rwSpeedInMsg().wheelSpeeds[:n], dtype=float)
        nav = self.navAttInMsg()
        gyro = np.array(nav.omega_BN_B, dtype=float)
        q = _quaternion(np.array(nav.sigma_BN, dtype=float))
        cmd = np.array(self.rwMotorTorqueInMsg().motorTorque[:n], dtype=float)
        if self.noise:
            s = self.config.sensors
            speeds = speeds + self.rng.normal(0.0, s.wheel_speed_noise, n)
            gyro = gyro + self.rng.normal(0.0, s.gyro_noise, 3)
        self._rows.append(np.concatenate([[t], gyro, speeds, cmd, q]))
        step = self.estimator.step(t, gyro, speeds, cmd)
        report = step.to_dict()
        self.reports.append(report)
        for wheel, event, cause, p, est, std in step.events:
            self.events.append((step.t, wheel, event, cause, p, est, std))
            w = wheel - 1
            if event == "cleared":
                self.available[w] = True
            elif event in ("diagnosed", "final") and est is not None:
                k0 = self.config.wheels[w].motor_constant
                dead = cause == "K" and abs(est / k0) < self.dead_ratio
                self.available[w] = not dead
        self.availability.append(list(self.available))
        self._write(CurrentSimNanos)

    def _write(self, nanos: int) -> None:
        payload = messaging.RWAvailabilityMsgPayload()
        avail = [AVAILABLE if a else UNAVAILABLE for a in self.available]
        payload.wheelAvailability = avail + [AVAILABLE] * (messaging.MAX_EFF_CNT - self.n)
        self.rwAvailOutMsg.write(payload, nanos, self.moduleID)

    def telemetry_frame(self) -> Any:
        """What the module saw, in the columns ``memmae diagnose`` reads
        (``q1..q4``: the navigation attitude, exact)."""
        import pandas as pd

        from .telemetry import csv_times

        rows = np.array(self._rows)
        n = self.n
        cols: dict[str, Any] = {"t": csv_times(rows[:, 0])}
        for j, c in enumerate(("wx", "wy", "wz")):
            cols[c] = rows[:, 1 + j]
        for j in range(4):
            cols[f"q{j + 1}"] = rows[:, 4 + 2 * n + j]
        for i in range(n):
            cols[f"rw{i + 1}_speed"] = rows[:, 4 + i]
        for i in range(n):
            cols[f"rw{i + 1}_cmd"] = rows[:, 4 + n + i]
        return pd.DataFrame(cols)


class FaultInjector(sysModel.SysModel):
    """Applies faults to the motor torque commands on their way to the wheel
    effector: ``dead`` (no torque), ``gain`` (times the magnitude) and
    ``bias`` (plus the magnitude, N m); ``viscous`` and ``coulomb`` set the
    wheel's ``cViscous`` / ``fCoulomb`` to the magnitude inside their
    window (and back after it). Windows are ``[onset, end)``; wheels are
    1-based.
    """

    def __init__(self, faults: Sequence[FaultSpec], rw_effector: Any, n: int) -> None:
        super().__init__()
        self.ModelTag = "memmaeFaults"
        self.faults = tuple(faults)
        self.effector = rw_effector
        self.n = n
        self.cmdInMsg = messaging.ArrayMotorTorqueMsgReader()
        self.cmdOutMsg = messaging.ArrayMotorTorqueMsg()
        self._nominal: dict[int, tuple[float, float]] = {}

    def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802 - Basilisk's name
        for i in range(self.n):
            rw = self.effector.ReactionWheelData[i]
            self._nominal[i] = (float(rw.cViscous), float(rw.fCoulomb))
        self.cmdOutMsg.write(messaging.ArrayMotorTorqueMsgPayload(), CurrentSimNanos, self.moduleID)

    def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802 - Basilisk's name
        t = CurrentSimNanos / 1e9
        torque = list(self.cmdInMsg().motorTorque)
        friction = {i: list(v) for i, v in self._nominal.items()}
        for f in self.faults:
            # the torque written now acts over [t, t + dt): a fault acts on it
            # when it is active at t
            if not f.active(t):
                continue
            i = f.wheel - 1
            if f.kind == "dead":
                torque[i] = 0.0
            elif f.kind == "gain":
                torque[i] *= f.magnitude
            elif f.kind == "bias":
                torque[i] += f.magnitude
            elif f.kind == "viscous":
                friction[i][0] = f.magnitude
            elif f.kind == "coulomb":
                friction[i][1] = f.magnitude
        for i, (b, c) in friction.items():
            rw = self.effector.ReactionWheelData[i]
            rw.cViscous, rw.fCoulomb = b, c
        payload = messaging.ArrayMotorTorqueMsgPayload()
        payload.motorTorque = torque
        self.cmdOutMsg.write(payload, CurrentSimNanos, self.moduleID)


def _quaternion(sigma: np.ndarray) -> np.ndarray:
    """The vector-first quaternion (``q4 >= 0``) of the MRPs ``sigma``."""
    s2 = float(sigma @ sigma)
    q = np.concatenate([2.0 * sigma, [1.0 - s2]]) / (1.0 + s2)
    return -q if q[3] < 0 else q


def _dcm(q: np.ndarray) -> np.ndarray:
    """``[RN]`` of a vector-first quaternion rotating inertial to reference axes."""
    v, s = q[:3], q[3]
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (s * s - v @ v) * np.eye(3) + 2.0 * np.outer(v, v) - 2.0 * s * vx


class Guidance(sysModel.SysModel):
    """memmae's maneuvers (target and sinusoidal, chained by their start
    times) as Basilisk's attitude reference, ``attRefOutMsg``: the MRPs of
    ``[RN]`` and the reference rate and acceleration in inertial axes, by
    central differences of the reference DCM."""

    def __init__(self, maneuvers: Sequence[Maneuver]) -> None:
        super().__init__()
        self.ModelTag = "memmaeGuidance"
        self.maneuvers = tuple(maneuvers)
        self.attRefOutMsg = messaging.AttRefMsg()

    def _dcm_at(self, t: float) -> np.ndarray:
        m = self.maneuvers[0]
        for later in self.maneuvers[1:]:
            if t >= later.start:
                m = later
        since = t - m.start
        if m.kind == "target":
            e = m.euler_deg
        else:
            e = tuple(
                a * math.sin(2.0 * math.pi * since / p)
                for a, p in zip(m.amplitude_deg, m.period, strict=True)
            )
        q = np.asarray(_core.quat_from_euler_deg(*e), dtype=float).reshape(4)
        return _dcm(q)

    def _omega_n(self, t: float, h: float) -> np.ndarray:
        c = self._dcm_at(t)
        dc = (self._dcm_at(t + h) - self._dcm_at(t - h)) / (2.0 * h)
        wx = -dc @ c.T  # dC/dt = -[w x] C, w in reference axes
        w_r = np.array([wx[2, 1], wx[0, 2], wx[1, 0]])
        return c.T @ w_r

    def Reset(self, CurrentSimNanos: int) -> None:  # noqa: N802 - Basilisk's name
        self.UpdateState(CurrentSimNanos)

    def UpdateState(self, CurrentSimNanos: int) -> None:  # noqa: N802 - Basilisk's name
        t = CurrentSimNanos / 1e9
        h = 1e-3
        c = self._dcm_at(t)
        # MRPs of [RN] (the shorter rotation)
        q4 = 0.5 * math.sqrt(max(1.0 + np.trace(c), 0.0))
        if q4 > 1e-6:
            v = np.array([c[1, 2] - c[2, 1], c[2, 0] - c[0, 2], c[0, 1] - c[1, 0]]) / (4.0 * q4)
            sigma = v / (1.0 + q4)
        else:  # a half turn: not met by memmae's maneuvers
            sigma = np.zeros(3)
        payload = messaging.AttRefMsgPayload()
        payload.sigma_RN = sigma.tolist()
        payload.omega_RN_N = self._omega_n(t, h).tolist()
        payload.domega_RN_N = (
            (self._omega_n(t + h, h) - self._omega_n(t - h, h)) / (2 * h)
        ).tolist()
        self.attRefOutMsg.write(payload, CurrentSimNanos, self.moduleID)


@dataclass
class Flight:
    """A Basilisk simulation set up by :func:`build`, with its parts."""

    sim: Any
    config: SpacecraftConfig
    memmae: MemmaeModule
    injector: FaultInjector
    rw_effector: Any
    duration: float
    parts: dict[str, Any] = field(default_factory=dict)
    #: Whether memmae's availability message feeds the torque mapping.
    fdir: bool = False

    def run(self) -> Flight:
        """Runs the whole flight."""
        self.sim.InitializeSimulation()
        self.sim.ConfigureStopTime(_ns(self.duration))
        self.sim.ExecuteSimulation()
        return self

    def truth_frame(self) -> Any:
        """The true state at each sample (``truth.csv``'s columns): attitude
        from the hub's MRPs, body rate, wheel speeds, which wheels are faulty."""
        import pandas as pd

        from .telemetry import csv_times

        state, speeds = self.parts["state_log"], self.parts["speed_log"]
        t = np.array(state.times()) / 1e9
        q = np.array([_quaternion(s) for s in np.array(state.sigma_BN)])
        w = np.array(state.omega_BN_B)
        n = self.config.wheel_count
        wheel = np.array(speeds.wheelSpeeds)[:, :n]
        cols: dict[str, Any] = {"t": csv_times(t)}
        for i in range(4):
            cols[f"q{i + 1}"] = q[:, i]
        for i, c in enumerate(("wx", "wy", "wz")):
            cols[c] = w[:, i]
        for i in range(n):
            cols[f"rw{i + 1}_speed"] = wheel[:, i]
        for i in range(n):
            active = [
                any(f.wheel == i + 1 and f.active(x) for f in self.injector.faults) for x in t
            ]
            cols[f"rw{i + 1}_faulty"] = np.array(active, dtype=np.int8)
        if self.fdir:
            # the builtin engine's action names: an unavailable wheel is excluded
            avail = np.array(self.memmae.availability, dtype=bool)[: len(t)]
            for i in range(n):
                cols[f"rw{i + 1}_action"] = np.where(avail[:, i], "nominal", "excluded")
        return pd.DataFrame(cols)

    def write(self, out: Any, inputs: tuple[Any, ...] = ()) -> list[Any]:
        """``telemetry.csv`` (what memmae saw), ``truth.csv`` and
        ``spacecraft.toml`` (the configuration derived from the Basilisk
        objects), as ``memmae simulate`` writes them; all or none."""
        from .simulation import write_outputs

        telemetry = self.memmae.telemetry_frame()
        return write_outputs(out, telemetry, self.truth_frame(), self.config, inputs)


def build(
    preset: str = "reference",
    maneuver: Maneuver | Sequence[Maneuver] | None = None,
    faults: Sequence[FaultSpec] = (),
    duration: float = 60.0,
    *,
    seed: int = 0,
    method: str = "memmae",
    fdir: bool = False,
    dt: float = 0.1,
) -> Flight:
    """A Basilisk flight of memmae's ``preset`` spacecraft (the same wheels,
    inertia and friction coefficients) flying memmae's maneuvers
    (:class:`Guidance`) with Basilisk's ``mrpFeedback`` and ``rwMotorTorque``, point-mass
    gravity and the gravity-gradient torque of a 500 km circular orbit, the
    faults injected by :class:`FaultInjector`, and memmae in the loop.
    ``fdir=True`` feeds memmae's ``RWAvailabilityMsg`` to the torque
    mapping."""
    from Basilisk.fswAlgorithms import attTrackingError, mrpFeedback, rwMotorTorque
    from Basilisk.simulation import (
        GravityGradientEffector,
        reactionWheelStateEffector,
        simpleNav,
        spacecraft,
    )
    from Basilisk.utilities import (
        SimulationBaseClass,
        orbitalMotion,
        simIncludeGravBody,
        simIncludeRW,
    )

    if maneuver is None:
        maneuvers: tuple[Maneuver, ...] = (Maneuver.target(0.0, 0.0, 0.0),)
    elif isinstance(maneuver, Maneuver):
        maneuvers = (maneuver,)
    else:
        maneuvers = tuple(maneuver)
    model = SpacecraftConfig.preset(preset)
    task, process = "task", "process"
    sim = SimulationBaseClass.SimBaseClass()
    sim.SetProgressBar(False)
    proc = sim.CreateNewProcess(process)
    proc.addTask(sim.CreateNewTask(task, _ns(dt)))

    factory = simIncludeRW.rwFactory()
    for w in model.wheels:
        factory.create(
            "custom",
            list(w.axis),
            Js=float(w.inertia),
            u_max=float(w.max_torque),
            Omega_max=float(w.max_speed * 30.0 / math.pi),  # the factory takes rpm
            fCoulomb=float(w.coulomb),
            cViscous=float(w.viscous),
            fStatic=float(w.coulomb + w.stribeck),
            # Basilisk's start-up Coulomb law tanh(10 Ω / β) is then memmae's smooth sign
            betaStatic=float(10.0 * model.sign_eps),
            useRWfriction=True,
            RWModel=messaging.BalancedWheels,
        )
    rws = list(factory.rwList.values())
    wheel_inertia = sum(
        float(r.Js) * np.outer(np.ravel(r.gsHat_B), np.ravel(r.gsHat_B))
        + float(r.Jt) * (np.eye(3) - np.outer(np.ravel(r.gsHat_B), np.ravel(r.gsHat_B)))
        for r in rws
    )
    hub = np.array(model.inertia) - wheel_inertia
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "memmaeSat"
    sc.hub.mHub = 50.0
    sc.hub.IHubPntBc_B = hub.tolist()
    sim.AddModelToTask(task, sc, 1)
    rw_effector = reactionWheelStateEffector.ReactionWheelStateEffector()
    rw_effector.ModelTag = "rwCluster"
    factory.addToSpacecraft(rw_effector.ModelTag, rw_effector, sc)
    sim.AddModelToTask(task, rw_effector, 2)

    gravity = simIncludeGravBody.gravBodyFactory()
    earth = gravity.createEarth()
    earth.isCentralBody = True
    gravity.addBodiesTo(sc)
    gg = GravityGradientEffector.GravityGradientEffector()
    gg.ModelTag = "gravityGradient"
    gg.addPlanetName(earth.planetName)
    sc.addDynamicEffector(gg)
    sim.AddModelToTask(task, gg, 3)
    oe = orbitalMotion.ClassicElements()
    oe.a, oe.e, oe.i = 6_871_000.0, 0.0, 0.9
    oe.Omega, oe.omega, oe.f = 0.3, 0.0, 0.1
    r, v = orbitalMotion.elem2rv(earth.mu, oe)
    sc.hub.r_CN_NInit, sc.hub.v_CN_NInit = r, v

    nav = simpleNav.SimpleNav()
    nav.ModelTag = "nav"
    sim.AddModelToTask(task, nav)
    reference = Guidance(maneuvers)
    sim.AddModelToTask(task, reference, 10)
    error = attTrackingError.attTrackingError()
    error.ModelTag = "attError"
    sim.AddModelToTask(task, error)
    control = mrpFeedback.mrpFeedback()
    control.ModelTag = "mrpFeedback"
    j_max = float(np.max(np.linalg.eigvalsh(np.array(model.inertia))))
    wn = 0.4  # rad/s, memmae's own controller bandwidth
    control.K = 4.0 * j_max * wn * wn
    control.P = 2.0 * j_max * wn
    control.Ki = -1.0
    sim.AddModelToTask(task, control)
    mapping = rwMotorTorque.rwMotorTorque()
    mapping.ModelTag = "rwMotorTorque"
    mapping.controlAxes_B = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    sim.AddModelToTask(task, mapping)
    config = spacecraft_config(np.array(sc.hub.IHubPntBc_B), rws, sensors=model.sensors)
    injector = FaultInjector(faults, rw_effector, len(rws))
    sim.AddModelToTask(task, injector, -2)
    fdd = MemmaeModule(config, method, seed=seed)
    sim.AddModelToTask(task, fdd, -3)

    vehicle = messaging.VehicleConfigMsg().write(
        messaging.VehicleConfigMsgPayload(ISCPntB_B=np.array(model.inertia).ravel().tolist())
    )
    rw_params = factory.getConfigMessage()
    nav.scStateInMsg.subscribeTo(sc.scStateOutMsg)
    error.attNavInMsg.subscribeTo(nav.attOutMsg)
    error.attRefInMsg.subscribeTo(reference.attRefOutMsg)
    control.guidInMsg.subscribeTo(error.attGuidOutMsg)
    control.vehConfigInMsg.subscribeTo(vehicle)
    control.rwParamsInMsg.subscribeTo(rw_params)
    control.rwSpeedsInMsg.subscribeTo(rw_effector.rwSpeedOutMsg)
    mapping.rwParamsInMsg.subscribeTo(rw_params)
    mapping.vehControlInMsg.subscribeTo(control.cmdTorqueOutMsg)
    if fdir:
        mapping.rwAvailInMsg.subscribeTo(fdd.rwAvailOutMsg)
    injector.cmdInMsg.subscribeTo(mapping.rwMotorTorqueOutMsg)
    rw_effector.rwMotorCmdInMsg.subscribeTo(injector.cmdOutMsg)
    fdd.rwSpeedInMsg.subscribeTo(rw_effector.rwSpeedOutMsg)
    fdd.navAttInMsg.subscribeTo(nav.attOutMsg)
    fdd.rwMotorTorqueInMsg.subscribeTo(mapping.rwMotorTorqueOutMsg)
    state_log = sc.scStateOutMsg.recorder()
    speed_log = rw_effector.rwSpeedOutMsg.recorder()
    sim.AddModelToTask(task, state_log)
    sim.AddModelToTask(task, speed_log)
    parts = {
        "state_log": state_log,
        "speed_log": speed_log,
        "spacecraft": sc,
        "nav": nav,
        "control": control,
        "mapping": mapping,
        "gravity": gravity,
        "vehicle": vehicle,
        "rw_params": rw_params,
        "factory": factory,
        "gravity_gradient": gg,
        "reference": reference,
        "error": error,
    }
    return Flight(sim, config, fdd, injector, rw_effector, duration, parts, fdir)
