"""A user's own data: telemetry in other columns and units through a mapping
file, DataFrames and arrays, spacecraft templates and presets, the JSON
record, and scenario files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import memmae
import numpy as np
import pandas as pd
import pytest
from memmae import Scenario, SpacecraftConfig
from memmae.cli import main
from memmae.columns import ColumnMap
from memmae.config import template
from memmae.errors import InputError, TelemetryError
from memmae.telemetry import read_telemetry

MAPPING = """\
[time]
column = "utc"
unit = "iso"

[gyro]
columns = ["rate_x", "rate_y", "rate_z"]
unit = "deg/s"

[wheel_speed]
columns = ["whl1_rpm", "whl2_rpm", "whl3_rpm"]
unit = "rpm"

[wheel_cmd]
columns = ["whl1_mNm", "whl2_mNm", "whl3_mNm"]
unit = "mNm"
"""


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--scenario", "comparison", "--seed", "4", "--out", str(d)]) == 0
    return d


def _users_file(sim: Path, path: Path) -> None:
    """The SI telemetry as a user's file: ISO time, deg/s, rpm, mN m, own names."""
    si = pd.read_csv(sim / "telemetry.csv")
    ms = np.round(si["t"].to_numpy() * 1000).astype("int64")
    stamps = pd.Timestamp("2026-03-01T12:00:00Z") + pd.to_timedelta(ms, unit="ms")
    own = pd.DataFrame({"utc": stamps.strftime("%Y-%m-%dT%H:%M:%S.%fZ")})
    for axis, c in zip("xyz", ("wx", "wy", "wz"), strict=False):
        own[f"rate_{axis}"] = np.degrees(si[c])
    own["status_word"] = 7  # a column memmae does not use
    for i in (1, 2, 3):
        own[f"whl{i}_rpm"] = si[f"rw{i}_speed"] * 30.0 / math.pi
        own[f"whl{i}_mNm"] = si[f"rw{i}_cmd"] * 1e3
    own.to_csv(path, index=False)


def _events(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "events.csv", keep_default_na=False)


def test_rpm_degrees_and_iso_through_a_mapping_give_the_events_of_the_si_file(
    sim: Path, tmp_path: Path
) -> None:
    _users_file(sim, tmp_path / "mine.csv")
    (tmp_path / "columns.toml").write_text(MAPPING)
    si, own = tmp_path / "si", tmp_path / "own"
    cfg = str(sim / "spacecraft.toml")
    assert main(["diagnose", str(sim / "telemetry.csv"), "--config", cfg, "--out", str(si)]) == 0
    argv = ["diagnose", str(tmp_path / "mine.csv"), "--spacecraft", cfg]
    argv += ["--columns", str(tmp_path / "columns.toml"), "--out", str(own)]
    assert main(argv) == 0
    a, b = _events(si), _events(own)
    assert len(a) >= 6 and {"flagged", "diagnosed", "final"} <= set(a["event"])
    assert a[["t", "wheel", "event", "cause"]].equals(b[["t", "wheel", "event", "cause"]])
    # unit round trips change the last bits of the inputs only
    for c in ("probability", "estimate", "estimate_std"):
        x = pd.to_numeric(a[c], errors="coerce").to_numpy()
        y = pd.to_numeric(b[c], errors="coerce").to_numpy()
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-12)
    # times on the sample grid in what people read
    assert all(len(str(t).split(".")[-1]) <= 9 for t in a["t"])
    record = json.loads((own / "diagnosis.json").read_text())
    assert record["telemetry"]["epoch"].startswith("2026-03-01T12:00:00")
    assert [e["event"] for e in record["events"]] == list(b["event"])
    assert record["summary"][0].startswith("RW1 flagged at 14")


def test_a_mapping_mistake_is_one_line_naming_it(
    sim: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _users_file(sim, tmp_path / "mine.csv")
    cases = {
        "[gyro]\nunit = 'furlong/s'\n": "gyro.unit: unknown unit 'furlong/s'",
        "[gyros]\nunit = 'deg/s'\n": "unknown table [gyros]",
        "[gyro]\ncolumns = ['a', 'b']\n": "gyro.columns: expected 3 columns",
        MAPPING.replace("whl2_rpm", "whl9_rpm"): "column 'whl9_rpm' named in",
        MAPPING.replace('unit = "iso"', 'unit = "ms"').replace('"utc"', '"rate_x"'): (
            "column 'rate_x' is mapped twice"
        ),
    }
    for text, expected in cases.items():
        (tmp_path / "columns.toml").write_text(text)
        capsys.readouterr()
        argv = ["diagnose", str(tmp_path / "mine.csv"), "--config", "reference"]
        argv += ["--columns", str(tmp_path / "columns.toml"), "--out", str(tmp_path / "o")]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expected in err[0], (expected, err)
        assert not (tmp_path / "o").exists(), expected
    # without a mapping the missing column says how to map it
    capsys.readouterr()
    argv = ["diagnose", str(tmp_path / "mine.csv"), "--config", "reference"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    assert "missing column t; columns of other names" in capsys.readouterr().err


def test_dataframes_and_arrays_read_like_the_file(sim: Path) -> None:
    path = sim / "telemetry.csv"
    whole = read_telemetry(path)
    frame = read_telemetry(pd.read_csv(path))
    arrays = read_telemetry((whole.t, whole.gyro, whole.wheel_speed, whole.cmd))
    named = read_telemetry(
        {"t": whole.t, "gyro": whole.gyro, "wheel_speed": whole.wheel_speed, "cmd": whole.cmd}
    )
    for tel in (frame, arrays, named):
        for key in ("t", "gyro", "wheel_speed", "cmd"):
            np.testing.assert_array_equal(getattr(tel, key), getattr(whole, key))
        assert tel.dt == whole.dt
    cfg = SpacecraftConfig.load(sim / "spacecraft.toml")
    ref = memmae.diagnose(whole, cfg).events
    assert memmae.diagnose(path, sim / "spacecraft.toml").events == ref
    assert memmae.diagnose(pd.read_csv(path), cfg).events == ref
    assert memmae.diagnose((whole.t, whole.gyro, whole.wheel_speed, whole.cmd), "reference").events
    # the mapping applies to a DataFrame too
    own = pd.read_csv(path).rename(columns={"wx": "gx"})
    own[["gx", "wy", "wz"]] = np.degrees(own[["gx", "wy", "wz"]])
    cmap = ColumnMap.from_dict({"gyro": {"columns": ["gx", "wy", "wz"], "unit": "deg/s"}})
    np.testing.assert_allclose(read_telemetry(own, columns=cmap).gyro, whole.gyro, rtol=1e-15)
    with pytest.raises(TelemetryError, match=r"gyro: expected shape \(\d+, 3\)"):
        read_telemetry((whole.t, whole.gyro[:, :2], whole.wheel_speed, whole.cmd))
    with pytest.raises(TelemetryError, match="wheel_speed has 3 wheels but cmd has 2"):
        read_telemetry((whole.t, whole.gyro, whole.wheel_speed, whole.cmd[:, :2]))
    with pytest.raises(TelemetryError, match="expected a file path, a pandas DataFrame"):
        read_telemetry(42)


@pytest.mark.parametrize("preset", ["reference", "pyramid4"])
def test_the_template_reads_back_to_its_preset_and_documents_every_key(
    preset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    assert main(["config", "template", "--spacecraft", preset]) == 0
    text = capsys.readouterr().out
    assert SpacecraftConfig.from_toml(text) == SpacecraftConfig.preset(preset)
    assert text == template(preset)
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line and not line.startswith(("#", "[")):
            assert lines[i - 1].startswith("#"), f"{line!r} has no comment"
    assert "# false_alarm_rate = 0.0001" in text  # tuning commented out at its default
    argv = ["config", "template", "--spacecraft", preset, "--out", str(tmp_path / "s.toml")]
    assert main(argv) == 0
    assert (tmp_path / "s.toml").read_text() == text
    # and a diagnosis takes the preset by name
    cfg = SpacecraftConfig.resolve(preset)
    assert cfg == SpacecraftConfig.load(tmp_path / "s.toml")


SCENARIO = """\
name = "comparison-as-a-file"
duration = 70.0

[[maneuvers]]
kind = "sinusoidal"
amplitude_deg = [20.0, 15.0, 25.0]
period = [30.0, 40.0, 50.0]

[[faults]]
kind = "dead"
wheel = 1
onset = 14.0
end = 28.0

[[faults]]
kind = "dead"
wheel = 2
onset = 44.0
end = 55.0

[[faults]]
kind = "dead"
wheel = 3
onset = 44.0
end = 55.0
"""


def test_a_scenario_file_flies_like_the_built_in_scenario(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(SCENARIO)
    for name, where in (("comparison", "a"), (str(tmp_path / "s.toml"), "b")):
        argv = ["simulate", "--scenario", name, "--seed", "3", "--out", str(tmp_path / where)]
        assert main(argv) == 0
    for f in ("telemetry.csv", "truth.csv", "spacecraft.toml"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()


def test_later_maneuvers_take_over_at_their_start(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text(
        'duration = 80.0\nspacecraft = "pyramid4"\n'
        '[[maneuvers]]\nkind = "target"\neuler_deg = [30.0, 0.0, 0.0]\n'
        '[[maneuvers]]\nkind = "target"\nstart = 40.0\neuler_deg = [0.0, 0.0, 50.0]\n'
        '[[faults]]\nkind = "gain"\nwheel = 4\nmagnitude = 0.5\nonset = 10.0\n'
    )
    s = Scenario.load(tmp_path / "s.toml")
    assert s.name == "s" and len(s.maneuvers) == 2 and s.faults[0].end is None
    run = memmae.simulate(s, seed=0)
    assert run.wheel_count == 4  # the file's spacecraft
    first = memmae._core.quat_from_euler_deg(30.0, 0.0, 0.0)
    second = memmae._core.quat_from_euler_deg(0.0, 0.0, 50.0)
    k39, k79 = int(np.searchsorted(run.t, 39.0)), len(run.t) - 1
    assert memmae._core.angle_between_deg(run.q_true[k39 : k39 + 1], first)[0] < 1.0
    assert memmae._core.angle_between_deg(run.q_true[k79:], second)[0] < 1.0
    # the same run without the second maneuver stays at the first target
    one = memmae.simulate(Scenario("one", s.maneuver, s.faults, 80.0), run.spacecraft, seed=0)
    np.testing.assert_array_equal(one.q_true[: k39 + 1], run.q_true[: k39 + 1])
    assert memmae._core.angle_between_deg(one.q_true[k79:], first)[0] < 1.0


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("duration = 10.0\n[[faults]]\nkind = 'dead'\nwheel = 0\nonset = 1.0\n", "faults[1].wheel"),
        (
            "duration = 10.0\n[[faults]]\nkind = 'gain'\nwheel = 1\nonset = 1.0\n",
            "magnitude: missing",
        ),
        ("duration = 10.0\n[[faults]]\nkind = 'melt'\nwheel = 1\nonset = 1.0\n", "faults[1].kind"),
        ("name = 'x'\n", "duration: missing"),
        ("duration = 10.0\n[[maneuvers]]\nkind = 'target'\n", "maneuvers[1].euler_deg: missing"),
        (
            "duration = 10.0\n[[maneuvers]]\nkind = 'target'\neuler_deg = [0, 0, 0]\n"
            "[[maneuvers]]\nkind = 'target'\nstart = 0.0\neuler_deg = [1, 0, 0]\n",
            "maneuvers[2].start",
        ),
        ("duration = 10.0\nwobble = 1\n", "wobble: unknown key"),
    ],
)
def test_a_scenario_file_mistake_names_the_key(
    text: str, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(InputError, match=expected.replace("[", r"\[").replace("]", r"\]")):
        Scenario.load(tmp_path / "s.toml")
    capsys.readouterr()
    argv = ["simulate", "--scenario", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(tmp_path / "s.toml") in err[0] and expected in err[0]


def test_help_shows_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    for command, shown in (
        ("simulate", "(default: 0)"),
        ("diagnose", "(default: memmae)"),
        ("campaign", "(default: memmae,emmae)"),
    ):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert shown in capsys.readouterr().out, command


def test_the_basilisk_engine_says_where_basilisk_lives(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the development environment has no Basilisk (it pins older packages)
    argv = ["simulate", "--scenario", "slew", "--engine", "basilisk", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".venv-basilisk/bin/memmae" in err[0]
    assert not (tmp_path / "o").exists()
