"""The command line end to end in a temporary folder."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from memmae import SpacecraftConfig, get_scenario
from memmae.cli import main


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "memmae", *args], capture_output=True, text=True, check=False
    )


def test_simulate_writes_telemetry_truth_and_config(tmp_path: Path) -> None:
    assert main(["simulate", "--scenario", "detection", "--seed", "3", "--out", str(tmp_path)]) == 0
    tel = pd.read_csv(tmp_path / "telemetry.csv")
    truth = pd.read_csv(tmp_path / "truth.csv")
    expected = ["t", "wx", "wy", "wz", "q1", "q2", "q3", "q4"]
    expected += [f"rw{i}_speed" for i in (1, 2, 3)] + [f"rw{i}_cmd" for i in (1, 2, 3)]
    assert list(tel.columns) == expected
    assert list(truth.columns) == ["t", "q1", "q2", "q3", "q4", "wx", "wy", "wz"] + [
        f"rw{i}_speed" for i in (1, 2, 3)
    ] + [f"rw{i}_faulty" for i in (1, 2, 3)]
    assert len(tel) == len(truth) == 1501
    # faulty columns follow the scenario's schedule, 0/1
    t = truth["t"].to_numpy()
    for spec in get_scenario("detection").faults:
        inside = (t >= spec.onset) & (t < spec.end)
        assert truth[f"rw{spec.wheel}_faulty"].to_numpy()[inside].min() == 1
    assert set(np.unique(truth[["rw1_faulty", "rw2_faulty", "rw3_faulty"]].to_numpy())) == {0, 1}
    # telemetry differs from truth by sensor noise only
    noise = tel["rw1_speed"] - truth["rw1_speed"]
    assert 0.03 < noise.std() < 0.07
    assert SpacecraftConfig.load(tmp_path / "spacecraft.toml") == SpacecraftConfig.reference()


def test_simulate_is_deterministic_in_bytes(tmp_path: Path) -> None:
    for d in ("a", "b"):
        assert (
            main(
                ["simulate", "--scenario", "nofault", "--duration", "5", "--out", str(tmp_path / d)]
            )
            == 0
        )
    assert (tmp_path / "a" / "telemetry.csv").read_bytes() == (
        tmp_path / "b" / "telemetry.csv"
    ).read_bytes()


def test_pyramid_and_config_file(tmp_path: Path) -> None:
    cfg = tmp_path / "p.toml"
    SpacecraftConfig.pyramid4().save(cfg)
    out = tmp_path / "o"
    assert (
        main(
            [
                "simulate",
                "--scenario",
                "slew",
                "--duration",
                "2",
                "--spacecraft",
                str(cfg),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "rw4_cmd" in pd.read_csv(out / "telemetry.csv").columns


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "--scenario", "nope", "--out", "x"], "unknown scenario 'nope'"),
        (["simulate", "--scenario", "slew"], "--out"),
        (["simulate", "--scenario", "slew", "--seed", "-3", "--out", "x"], "--seed"),
        (["simulate", "--scenario", "slew", "--duration", "abc", "--out", "x"], "--duration"),
        (["simulate", "--scenario", "slew", "--spacecraft", "cube", "--out", "x"], "--spacecraft"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_user_errors_are_one_line_with_status_2(args: list[str], needle: str) -> None:
    r = _run(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_malformed_toml_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[spacecraft\ninertia = 3\n")
    r = _run(
        "simulate", "--scenario", "slew", "--spacecraft", str(bad), "--out", str(tmp_path / "o")
    )
    assert r.returncode == 2 and "malformed TOML" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
