"""Spacecraft configuration: presets, TOML round trip, validation messages."""

from __future__ import annotations

import math
from pathlib import Path

import memmae
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from memmae import ConfigError, SpacecraftConfig, WheelConfig


@pytest.mark.parametrize("preset", ["reference", "pyramid4"])
def test_toml_round_trip(preset: str, tmp_path: Path) -> None:
    c = SpacecraftConfig.preset(preset)
    p = tmp_path / "sc.toml"
    c.save(p)
    assert SpacecraftConfig.load(p) == c


def test_defaults_follow_spec_3_3() -> None:
    c = SpacecraftConfig.from_toml("")
    assert c == SpacecraftConfig.reference()
    w = c.wheels[0]
    assert (w.inertia, w.motor_constant, w.max_current) == (0.01, 0.04, 5.0)
    assert w.max_torque == pytest.approx(0.2)
    assert w.max_speed == pytest.approx(6000 * math.pi / 30)
    assert (w.viscous, w.coulomb, w.stribeck, w.stribeck_speed) == (4e-6, 2e-3, 1e-3, 5.0)
    assert c.sensors.dt == 0.1 and c.wheel_count == 3


def test_partial_wheel_tables_take_defaults() -> None:
    text = "\n".join(
        f"[[wheels]]\naxis = {a}\nviscous = 1e-5" for a in ("[1,0,0]", "[0,1,0]", "[0,0,1]")
    )
    c = SpacecraftConfig.from_toml(text)
    assert all(w.viscous == 1e-5 and w.coulomb == 2e-3 for w in c.wheels)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[spacecraft]\ninertai = 1", "spacecraft.inertai"),
        ("[spacecraft]\ninertia = [[1,0],[0,1]]", "spacecraft.inertia"),
        ("[spacecraft]\ninertia = [[-10,0,0],[0,12,0],[0,0,8]]", "spacecraft.inertia"),
        ("[spacecraft]\ninertia = [[10,1,0],[0,12,0],[0,0,8]]", "spacecraft.inertia"),
        ("[sensors]\ndt = -0.1", "sensors.dt"),
        ("[sensors]\ngyro_noise = nan", "sensors.gyro_noise"),
        ("[bogus]\nx = 1", "bogus"),
        (
            "[[wheels]]\naxis=[1,0,0]\n[[wheels]]\naxis=[0,1,0]\n[[wheels]]\naxis=[0,0,1]\nviscous=-1",
            "wheels[3].viscous",
        ),
        (
            "[[wheels]]\naxis=[1,0,0]\n[[wheels]]\naxis=[0,1,0]\n[[wheels]]\naxis=[0,0,0]",
            "wheels[3].axis",
        ),
        (
            "[[wheels]]\naxis=[1,0,0]\n[[wheels]]\naxis=[0,1,0]\n[[wheels]]\naxis=[1,0,0]",
            "linearly dependent",
        ),
        (
            "[[wheels]]\naxis=[1,0,0]\ninertia=0\n[[wheels]]\naxis=[0,1,0]\n[[wheels]]\naxis=[0,0,1]",
            "wheels[1].inertia",
        ),
        (
            "[[wheels]]\naxis=[1,0,0]\nspeed=3\n[[wheels]]\naxis=[0,1,0]\n[[wheels]]\naxis=[0,0,1]",
            "wheels[1].speed",
        ),
        ("[[wheels]]\naxis=[1,0,0]\n[[wheels]]\naxis=[0,1,0]", "3 to 8 wheels"),
        ("[spacecraft\n", "malformed TOML"),
    ],
)
def test_validation_errors_name_the_key(text: str, key: str) -> None:
    with pytest.raises(ConfigError) as e:
        SpacecraftConfig.from_toml(text)
    assert key in str(e.value)


def test_wheel_config_is_constructible_in_python() -> None:
    wheels = tuple(WheelConfig(axis=a, viscous=1e-5) for a in ((1, 0, 0), (0, 1, 0), (0, 0, 1)))
    c = SpacecraftConfig(wheels=wheels)
    assert c.to_core().wheel_count == 3
    with pytest.raises(ConfigError, match=r"wheels\[2\]\.axis"):
        SpacecraftConfig(wheels=(wheels[0], WheelConfig(axis=(0, 2, 0)), wheels[2]))


# within the documented physical ranges (motor constant [1e-5, 10] N m/A,
# viscous [0, 0.1] N m s/rad, Coulomb [0, 10] N m)
_pos = st.floats(min_value=1e-5, max_value=10.0, allow_nan=False, allow_infinity=False)
_nonneg = st.floats(min_value=0.0, max_value=0.1, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    j=st.tuples(st.floats(5, 50), st.floats(5, 50), st.floats(5, 50)),
    inertia=st.floats(1e-3, 0.05),
    k=_pos,
    b=_nonneg,
    c=_nonneg,
    dt=st.floats(0.01, 1.0),
)
def test_any_valid_config_round_trips(j, inertia, k, b, c, dt) -> None:
    wheels = tuple(
        WheelConfig(axis=a, inertia=inertia, motor_constant=k, viscous=b, coulomb=c)
        for a in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    )
    cfg = SpacecraftConfig(
        inertia=((j[0], 0.0, 0.0), (0.0, j[1], 0.0), (0.0, 0.0, j[2])),
        wheels=wheels,
        sensors=memmae.SensorConfig(dt=dt),
    )
    assert SpacecraftConfig.from_toml(cfg.to_toml()) == cfg
