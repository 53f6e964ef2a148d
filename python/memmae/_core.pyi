"""Type stubs of the Rust extension ``memmae._core`` (checked by mypy.stubtest)."""

from collections.abc import Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt
from typing_extensions import disjoint_base

__version__: str
FILTER_SCALAR: str

@final
class Spacecraft:
    """A validated spacecraft of 3 to 8 wheels (SI units)."""

    def __new__(
        cls,
        inertia: npt.NDArray[np.float64],
        axes: npt.NDArray[np.float64],
        wheel_inertia: npt.NDArray[np.float64],
        motor_constant: npt.NDArray[np.float64],
        max_current: npt.NDArray[np.float64],
        max_speed: npt.NDArray[np.float64],
        viscous: npt.NDArray[np.float64],
        coulomb: npt.NDArray[np.float64],
        stribeck: npt.NDArray[np.float64],
        stribeck_speed: npt.NDArray[np.float64],
        sign_eps: float = 0.05,
    ) -> Spacecraft: ...
    @property
    def wheel_count(self) -> int: ...

@final
class SimSample:
    """One closed-loop sample."""

    @property
    def t(self) -> float: ...
    @property
    def gyro(self) -> list[float]: ...
    @property
    def attitude(self) -> list[float]: ...
    @property
    def wheel_speed(self) -> list[float]: ...
    @property
    def cmd(self) -> list[float]: ...
    @property
    def q_true(self) -> list[float]: ...
    @property
    def w_true(self) -> list[float]: ...
    @property
    def wheel_speed_true(self) -> list[float]: ...
    @property
    def faulty(self) -> list[bool]: ...
    @property
    def action(self) -> list[int]: ...
    @property
    def reconfigured(self) -> bool: ...

@final
class Simulator:
    """The closed-loop simulator."""

    def __new__(
        cls,
        spacecraft: Spacecraft,
        *,
        maneuver: tuple[str, list[float], list[float]],
        faults: list[tuple[int, str, float, float, float | None]],
        seed: int,
        plant_dt: float,
        smooth_dt: float,
        dt: float,
        gyro_noise: float,
        gyro_bias: list[float],
        wheel_speed_noise: float,
        attitude_noise: float,
        disturbances: list[bool],
        bandwidth: float,
        damping: float,
        fdir: bool = False,
        schedule: list[tuple[float, str, list[float], list[float]]] = ...,
    ) -> Simulator: ...
    @property
    def t(self) -> float: ...
    @property
    def wheel_count(self) -> int: ...
    def step(self, cmd: npt.NDArray[np.float64] | None = None) -> SimSample: ...
    def run(self, samples: int) -> dict[str, Any]: ...

_Event = tuple[int, str, str | None, float | None, float | None]

OPTIONS: list[dict[str, Any]]
"""The estimators' tuning options (``key``, ``table``, ``methods``, ``default``, ``unit``)."""
CAUSES: list[dict[str, Any]]
"""The cause table (``letter``, ``unit``, ``meaning``, domain, default tuning)."""
SHOWS_CLEARLY: float
"""Noise floors above the step-1 threshold at which a flagged wheel's fault clearly shows."""
SMOOTH_DT: float
"""The simulator's default plant step on a smooth sample, s (``smooth_dt``)."""
FAULT_KINDS: dict[str, str]
"""Fault kind name (``dead``, ``gain``, ...) to the letter of its cause."""

def validate_sensors(
    dt: float,
    gyro_noise: float,
    gyro_bias: list[float] | tuple[float, float, float],
    wheel_speed_noise: float,
    attitude_noise: float,
) -> None:
    """Checks sensor settings as the simulator does (noise may be zero)."""

def detection_sweep(
    spacecraft: Any,
    false_alarm_rates: Sequence[float],
    t: Any,
    gyro: Any,
    wheel_speeds: Any,
    wheel_cmds: Any,
    *,
    first_row: int = 1,
    **options: Any,
) -> npt.NDArray[np.bool_]:
    """MEMMAE's step 1 at each false-alarm setting (per wheel-hour) over
    the same data in one pass with the GIL released: the flags, shape
    ``(settings, rows, N)``, that ``Memmae(spacecraft, false_alarm_rate=r,
    detect_only=1, **options).run(...)["flagged"]`` gives for each ``r``."""

def euler321_deg(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``[roll, pitch, yaw]`` (deg, 3-2-1) of each row quaternion (scalar last)."""

def quat_from_euler_deg(roll: float, pitch: float, yaw: float) -> list[float]:
    """The quaternion (scalar last, q4 >= 0) of Euler angles in degrees (3-2-1)."""

def angle_between_deg(q: npt.NDArray[np.float64], target: list[float]) -> npt.NDArray[np.float64]:
    """Rotation angle (deg) from each row attitude to ``target``."""

@final
class Step:
    """One step's report, the same shape for every method (wheels 1-based in dicts)."""

    @property
    def t(self) -> float: ...
    @property
    def flagged(self) -> list[bool]: ...
    @property
    def state(self) -> list[int]: ...
    @property
    def statistic(self) -> list[float]: ...
    @property
    def threshold(self) -> list[float]: ...
    @property
    def kappa(self) -> list[float]: ...
    @property
    def beta(self) -> list[float]: ...
    @property
    def faulty_wheels(self) -> list[int]: ...
    @property
    def mode(self) -> int: ...
    @property
    def probabilities(self) -> dict[int, dict[str, float]]: ...
    @property
    def causes(self) -> dict[int, str | None]: ...
    @property
    def estimates(self) -> dict[int, float]: ...
    @property
    def estimate_stds(self) -> dict[int, float]: ...
    @property
    def events(
        self,
    ) -> list[tuple[int, str, str | None, float | None, float | None, float | None]]: ...
    @property
    def fused_state(self) -> list[float]: ...
    @property
    def hypothesis_probabilities(self) -> list[float]: ...
    @property
    def ekf_steps(self) -> int: ...
    @property
    def skipped(self) -> bool: ...
    @property
    def rejected(self) -> bool: ...
    @property
    def restarted(self) -> bool: ...
    def to_dict(self) -> dict[str, Any]: ...

@disjoint_base
class Diagnoser:
    """A fault detector / diagnoser: streaming ``step`` and batch ``run``.

    ``run`` returns a dict with ``t`` (n,), per wheel (n, N): ``flagged``,
    ``state`` (0 healthy, 1 flagged, 2 held), ``statistic``, ``threshold``,
    ``kappa``, ``beta``, ``probability``,
    ``estimate``, ``estimate_std``, ``decision`` (-1 no bank, 0 pending, 16
    no fault, else the cause bitmask 1 K, 2 b, 4 c, 8 bias);
    ``probabilities`` (n, N, 5: no fault, K, b, c, bias); ``mode``,
    ``ekf_steps``, ``skipped``, ``rejected``, ``restarted`` (n,); ``fused_state`` (n, N + 3);
    ``hypothesis_probabilities`` (n, H; H = 0 for MEMMAE); ``events``.
    """

    @property
    def wheel_count(self) -> int: ...
    @property
    def skipped(self) -> int: ...
    @property
    def screen_counts(self) -> dict[str, int]: ...
    @property
    def hypotheses(self) -> list[str]: ...
    def step(self, t: float, gyro: Any, wheel_speeds: Any, wheel_cmds: Any) -> Step:
        """One sample.

        Args:
            t: sample time, s (increasing; a step of more than
                ``sensors.gap_samples`` sample times is a gap, after which the
                estimators restart).
            gyro: measured body rate ``[wx, wy, wz]``, rad/s (NaN: missing).
            wheel_speeds: measured wheel speeds, rad/s, RW1 first (NaN: missing).
            wheel_cmds: the torque commands issued at ``t`` and held over
                ``[t, t + dt)``, N m, RW1 first.

        Returns:
            The :class:`Step`: flags, states, statistics, estimates and the
            events of this sample.
        """
    def run(
        self,
        t: Any,
        gyro: Any,
        wheel_speeds: Any,
        wheel_cmds: Any,
        *,
        first_row: int = 1,
        flags_only: bool = False,
    ) -> dict[str, Any]:
        """Every sample at once, in Rust with the GIL released; the same
        numbers as :meth:`step` row by row.

        Args:
            t: sample times (n,), s.
            gyro: body rates (n, 3), rad/s.
            wheel_speeds: wheel speeds (n, N), rad/s.
            wheel_cmds: torque commands (n, N), N m, each held over the next sample.
            first_row: the 1-based row number of the first sample, for
                error messages about a chunk of a longer file.
            flags_only: collect only ``t`` and ``flagged`` (the same flags;
                the other columns are most of a nominal run's cost).

        Returns:
            The dict of arrays described in the class docstring (only
            ``t`` and ``flagged`` with ``flags_only``).
        """

@final
class Memmae(Diagnoser):
    """MEMMAE: a sequential test per wheel (step 1), cause banks for flagged wheels (step 2).

    Args:
        spacecraft: a ``memmae.SpacecraftConfig`` (its sample time, sensor
            noise and ``[detector]`` / ``[diagnoser]`` tables apply) or a
            ``_core.Spacecraft``.
        **options: tuning by name, each with its unit and default in
            ``memmae.estimators.OPTIONS`` (for example ``false_alarm_rate``,
            false alarms per wheel-hour; ``friction_allowance``, a fraction
            of the nominal friction); they take precedence over the
            configuration's tables.
    """

    def __new__(cls, spacecraft: Any, **options: Any) -> Memmae: ...

@final
class Emmae(Diagnoser):
    """EMMAE baseline: ``N + 1`` filters ("no fault" and "wheel i delivers an
    unknown torque"), or ``4 N + 1`` (one per wheel and cause) with ``full=True``.

    Args:
        spacecraft: as for :class:`Memmae`.
        full: the full-diagnostic bank, which also names the cause.
        **options: the EMMAE keys of ``memmae.estimators.OPTIONS``
            (``detection_probability``, the filters' process noise, ...).
    """

    def __new__(cls, spacecraft: Any, *, full: bool = False, **options: Any) -> Emmae: ...

@final
class Rls:
    """Recursive least squares (1 to 4 parameters) with stabilized forgetting."""

    def __new__(
        cls, theta0: list[float], *, forgetting_factor: float = 0.98, delta: float = 1e-4
    ) -> Rls: ...
    def step(self, x: Any, y: float) -> tuple[float, list[float]]: ...
    @property
    def theta(self) -> list[float]: ...
    @property
    def covariance(self) -> list[list[float]]: ...
