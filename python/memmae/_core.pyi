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
