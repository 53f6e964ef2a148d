"""Type stubs of the Rust extension ``memmae._core`` (checked by mypy.stubtest)."""

from typing import Any, final

import numpy as np
import numpy.typing as npt

__version__: str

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
        dt: float,
        gyro_noise: float,
        gyro_bias: list[float],
        wheel_speed_noise: float,
        attitude_noise: float,
        disturbances: list[bool],
        bandwidth: float,
        damping: float,
    ) -> Simulator: ...
    @property
    def t(self) -> float: ...
    @property
    def wheel_count(self) -> int: ...
    def step(self, cmd: npt.NDArray[np.float64] | None = None) -> SimSample: ...
    def run(self, samples: int) -> dict[str, Any]: ...

_Event = tuple[int, str, str | None, float | None, float | None]

@final
class MemmaeStep:
    """One MEMMAE step."""

    @property
    def t(self) -> float: ...
    @property
    def flagged(self) -> list[bool]: ...
    @property
    def statistic(self) -> list[float]: ...
    @property
    def kappa(self) -> list[float]: ...
    @property
    def beta(self) -> list[float]: ...
    @property
    def faulty_wheels(self) -> list[int]: ...
    @property
    def fault_mode(self) -> int | None: ...
    @property
    def probabilities(self) -> dict[int, dict[str, float]]: ...
    @property
    def causes(self) -> dict[int, str | None]: ...
    @property
    def estimates(self) -> dict[int, float]: ...
    @property
    def events(self) -> list[_Event]: ...
    @property
    def fused_state(self) -> list[float]: ...
    @property
    def ekf_steps(self) -> int: ...
    @property
    def skipped(self) -> bool: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class Memmae:
    """MEMMAE: RLS detection per wheel, EKF cause banks for flagged wheels."""

    def __new__(
        cls,
        spacecraft: Any,
        *,
        forgetting_factor: float = 0.7,
        false_alarm: float = 1e-6,
        clear_level: float = 0.05,
        confirm_samples: int = 2,
        clear_samples: int = 3,
        torque_noise: float | None = None,
        model_noise: float = 1e-3,
        probability_floor: float = 1e-4,
        ambiguity_ratio: float = 0.1,
        decision_probability: float = 0.9,
        body_torque_noise: float = 2e-3,
        wheel_torque_noise: float = 1e-3,
        dt: float | None = None,
        gyro_noise: float | None = None,
        wheel_speed_noise: float | None = None,
    ) -> Memmae: ...
    @property
    def wheel_count(self) -> int: ...
    @property
    def skipped(self) -> int: ...
    def step(self, t: float, gyro: Any, wheel_speeds: Any, wheel_cmds: Any) -> MemmaeStep: ...
    def run(
        self,
        t: npt.NDArray[np.float64],
        gyro: npt.NDArray[np.float64],
        wheel_speeds: npt.NDArray[np.float64],
        wheel_cmds: npt.NDArray[np.float64],
    ) -> dict[str, Any]: ...

@final
class EmmaeStep:
    """One EMMAE step."""

    @property
    def t(self) -> float: ...
    @property
    def probabilities(self) -> list[float]: ...
    @property
    def best(self) -> int: ...
    @property
    def flagged_wheel(self) -> int | None: ...
    @property
    def faulty_wheels(self) -> list[int]: ...
    @property
    def cause(self) -> str | None: ...
    @property
    def estimate(self) -> float: ...
    @property
    def fused_state(self) -> list[float]: ...
    @property
    def ekf_steps(self) -> int: ...
    @property
    def skipped(self) -> bool: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class Emmae:
    """EMMAE baseline: N + 1 filters, or 4 N + 1 with ``full=True``."""

    def __new__(
        cls,
        spacecraft: Any,
        *,
        full: bool = False,
        detection_probability: float = 0.9,
        probability_floor: float = 1e-4,
        body_torque_noise: float = 2e-3,
        wheel_torque_noise: float = 1e-3,
        torque_random_walk: float = 2e-2,
        dt: float | None = None,
        gyro_noise: float | None = None,
        wheel_speed_noise: float | None = None,
    ) -> Emmae: ...
    @property
    def wheel_count(self) -> int: ...
    @property
    def hypotheses(self) -> list[str]: ...
    def step(self, t: float, gyro: Any, wheel_speeds: Any, wheel_cmds: Any) -> EmmaeStep: ...
    def run(
        self,
        t: npt.NDArray[np.float64],
        gyro: npt.NDArray[np.float64],
        wheel_speeds: npt.NDArray[np.float64],
        wheel_cmds: npt.NDArray[np.float64],
    ) -> dict[str, Any]: ...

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
