"""Diagnosing recorded telemetry: reader checks, CLI, CSV == Parquet, model mismatch."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import memmae
import numpy as np
import pandas as pd
import pytest
from memmae import SpacecraftConfig, TelemetryError, get_scenario
from memmae.cli import main
from memmae.diagnosis import StreamingDiagnoser, diagnose
from memmae.metrics import detection_metrics
from memmae.telemetry import read_telemetry


@pytest.fixture(scope="module")
def detection_files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("detection")
    assert main(["simulate", "--scenario", "detection", "--seed", "7", "--out", str(d)]) == 0
    return d


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "memmae", *args], capture_output=True, text=True, check=False
    )


def test_cli_events_match_the_truth_and_the_in_process_run(
    detection_files: Path, tmp_path: Path
) -> None:
    d = detection_files
    r = _cli(
        "diagnose",
        str(d / "telemetry.csv"),
        "--config",
        str(d / "spacecraft.toml"),
        "--out",
        str(tmp_path),
    )
    assert r.returncode == 0, r.stderr
    assert "RW1 flagged at" in r.stdout and "cause K" in r.stdout and "no response" in r.stdout
    events = pd.read_csv(tmp_path / "events.csv")
    assert list(events.columns) == [
        "t",
        "wheel",
        "event",
        "cause",
        "probability",
        "estimate",
        "estimate_std",
    ]
    # every decided cause carries its size and a positive standard deviation
    decided_causes = events[(events.event == "diagnosed") & (events.cause != "none")]
    assert (decided_causes.estimate_std > 0).all() and decided_causes.estimate.notna().all()
    truth = pd.read_csv(d / "truth.csv")
    flagged = events[events.event == "flagged"]
    for row in flagged.itertuples():
        k = int(np.searchsorted(truth["t"].to_numpy(), row.t - 1e-9))
        assert truth[f"rw{row.wheel}_faulty"].iloc[k] == 1, row
    # every fault event of Table 3 flagged on exactly its wheels
    onsets = {(w, o) for w, o in zip(flagged.wheel, flagged.t, strict=False)}
    for spec in get_scenario("detection").faults:
        assert any(w == spec.wheel and spec.onset <= t < spec.end for w, t in onsets), spec
    decided = events[events.event == "diagnosed"]
    assert set(decided.cause) >= {"K"}
    status = pd.read_csv(tmp_path / "status.csv")
    assert list(status.columns[:5]) == ["t", "mode", "rw1_flagged", "rw2_flagged", "rw3_flagged"]
    assert len(status) == 1501
    # the in-process run on the simulated arrays gives the same events
    run = memmae.simulate(get_scenario("detection"), seed=7)
    direct = memmae.Memmae(SpacecraftConfig.reference()).run(
        run.t, run.gyro, run.wheel_speed, run.cmd
    )
    expected = pd.DataFrame(direct["events"], columns=events.columns)
    pd.testing.assert_frame_equal(events, expected, check_dtype=False)
    img = pytest.importorskip("matplotlib.image").imread(tmp_path / "report.png")
    assert img[..., :3].std() > 0.05


def test_csv_and_parquet_give_identical_results(detection_files: Path, tmp_path: Path) -> None:
    frame = pd.read_csv(detection_files / "telemetry.csv")
    frame.to_parquet(tmp_path / "telemetry.parquet")
    cfg = SpacecraftConfig.load(detection_files / "spacecraft.toml")
    a = diagnose(read_telemetry(detection_files / "telemetry.csv"), cfg)
    b = diagnose(read_telemetry(tmp_path / "telemetry.parquet"), cfg)
    assert a.events == b.events
    assert a.status.equals(b.status)


def test_streaming_gives_the_same_events(detection_files: Path) -> None:
    cfg = SpacecraftConfig.load(detection_files / "spacecraft.toml")
    tel = read_telemetry(detection_files / "telemetry.csv")
    s = StreamingDiagnoser(cfg)
    for k in range(len(tel)):
        s.feed(tel.t[k], tel.gyro[k], tel.wheel_speed[k], tel.cmd[k])
    assert s.events == diagnose(tel, cfg).events


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "tel.csv"
    p.write_text(text)
    return p


HEADER = "t,wx,wy,wz,rw1_speed,rw2_speed,rw3_speed,rw1_cmd,rw2_cmd,rw3_cmd\n"


def _rows(n: int, start: float = 0.0) -> list[str]:
    # small alternating values: real sensors never repeat exactly (a value
    # repeated three times in a row is a stuck sensor)
    def row(k: int) -> str:
        e = 1e-6 * (k + 1)
        w = 1e3 * e
        return f"{start + 0.1 * k:.1f},{e},{-e},{e},{1 + w},{2 - w},{3 + w},0,0,0\n"

    return [row(k) for k in range(n)]


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        (
            HEADER + "".join(_rows(3)) + "0.3,0,abc,0,1,2,3,0,0,0\n" + "".join(_rows(2, 0.4)),
            "row 4, column wy",
        ),
        (HEADER + "".join(_rows(3)) + "0.2,0,0,0,1,2,3,0,0,0\n", "row 4, column t: duplicated"),
        (HEADER + "".join(_rows(3)) + "0.1,0,0,0,1,2,3,0,0,0\n", "row 4, column t: decreasing"),
        (HEADER + "".join(_rows(3)) + "0.35,0,0,0,1,2,3,0,0,0\n", "row 4, column t: time step"),
        (HEADER.replace(",rw2_cmd", "") + "0,0,0,0,1,2,3,0,0\n", "missing column rw2_cmd"),
        (HEADER.replace("wy,", "") + "0,0,0,1,2,3,0,0,0\n", "missing column wy"),
        ("", "empty"),
        (HEADER, "no data rows"),
    ],
)
def test_bad_telemetry_names_row_and_column(tmp_path: Path, body: str, needle: str) -> None:
    p = _write(tmp_path, body)
    with pytest.raises(TelemetryError, match=needle):
        read_telemetry(p)
    cfg = tmp_path / "sc.toml"
    SpacecraftConfig.reference().save(cfg)
    r = _cli("diagnose", str(p), "--config", str(cfg), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and needle.split(":")[0] in r.stderr


def test_wheel_count_is_checked_against_the_config(tmp_path: Path) -> None:
    p = _write(tmp_path, HEADER + "".join(_rows(5)))
    with pytest.raises(TelemetryError, match="3 wheels .* configuration has 4"):
        read_telemetry(p, wheels=4)


def test_gaps_and_nan_are_counted_not_filled(tmp_path: Path) -> None:
    rows = _rows(10)
    rows[4] = "0.4,0,0,0,nan,2,3,0,0,0\n"
    rows[6] = "0.6,0,0,0,1,2,3,0,,0\n"  # missing command: previous command held, row skipped
    del rows[8]  # a one-sample gap
    tel = read_telemetry(_write(tmp_path, HEADER + "".join(rows)))
    assert (tel.gaps, tel.missing_samples, tel.nan_rows) == (1, 1, 2)
    assert tel.dt == pytest.approx(0.1) and len(tel) == 9
    assert np.isnan(tel.wheel_speed[6]).all() and tel.cmd[6, 1] == 0.0
    d = diagnose(tel, SpacecraftConfig.reference())
    assert d.skipped == 2 and not d.events


def _mismatched(cfg: SpacecraftConfig, j: tuple, f: tuple) -> SpacecraftConfig:
    wheels = tuple(
        dataclasses.replace(
            w, viscous=w.viscous * s, coulomb=w.coulomb * s, stribeck=w.stribeck * s
        )
        for w, s in zip(cfg.wheels, f, strict=False)
    )
    return cfg.with_changes(
        inertia=tuple(map(tuple, np.array(cfg.inertia) * np.diag(j))),
        wheels=wheels,
        sensors=dataclasses.replace(cfg.sensors, gyro_bias=(2e-5, -1e-5, 1.5e-5)),
    )


@pytest.mark.parametrize(
    ("j", "f"), [((1.1, 0.9, 1.1), (1.3, 0.7, 1.3)), ((0.9, 1.1, 0.9), (0.7, 1.3, 0.7))]
)
def test_model_mismatch_raises_no_false_alarm_and_still_finds_faults(j: tuple, f: tuple) -> None:
    cfg = _mismatched(SpacecraftConfig.reference(), j, f)
    for name in ("nofault", "detection"):
        scenario = get_scenario(name)
        for seed in (0, 1):
            run = memmae.simulate(scenario, seed=seed)
            r = memmae.make_estimator(cfg).run(run.t, run.gyro, run.wheel_speed, run.cmd)
            m = detection_metrics(run.t, r["flagged"], run.faulty, scenario.faults)
            assert m["false_alarms"] == 0, (name, seed)
            assert m["missed"] == 0 and all(e["isolated"] for e in m["events"]), (name, seed)
