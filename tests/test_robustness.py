"""Real telemetry's defects, one test per finding of the robustness issue:
wild samples, the sample time, gaps, outputs over inputs, resume checks,
malformed columns, the detector table, and the messages."""

from __future__ import annotations

import dataclasses
import io
import os
import subprocess
import sys
from pathlib import Path

import memmae
import numpy as np
import pandas as pd
import pytest
from memmae import SpacecraftConfig
from memmae.cli import main
from memmae.diagnosis import diagnose
from memmae.errors import ConfigError, InputError, TelemetryError
from memmae.telemetry import iter_telemetry, read_telemetry


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("sim")
    assert main(["simulate", "--scenario", "detection", "--seed", "1", "--out", str(d)]) == 0
    return d


def _diagnose(capsys, telemetry: Path, config: Path, out: Path, *extra: str):
    capsys.readouterr()
    rc = main(["diagnose", str(telemetry), "--config", str(config), "--out", str(out), *extra])
    cap = capsys.readouterr()
    return rc, cap.out.splitlines(), cap.err.strip().splitlines()


def _flags(lines: list[str]) -> list[str]:
    return [x for x in lines if "flagged at" in x]


@pytest.fixture(scope="module")
def clean_flags(sim: Path, tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    out = tmp_path_factory.mktemp("clean")
    cfg = SpacecraftConfig.load(sim / "spacecraft.toml")
    d = memmae.diagnose_file(sim / "telemetry.csv", cfg, out)
    lines = _flags(d.summary())
    assert len(lines) == 6
    return lines


# 1. one wild sample -------------------------------------------------------


@pytest.mark.parametrize(
    ("column", "value"),
    [("rw1_speed", 1e308), ("wx", 1e50), ("rw1_speed", 1e300), ("rw2_speed", np.inf)],
)
def test_one_wild_sample_is_rejected_counted_and_changes_nothing(
    capsys, sim: Path, tmp_path: Path, clean_flags: list[str], column: str, value: float
) -> None:
    df = pd.read_csv(sim / "telemetry.csv")
    df.loc[9, column] = value  # row 10
    p = tmp_path / "wild.csv"
    df.to_csv(p, index=False)
    rc, out, err = _diagnose(capsys, p, sim / "spacecraft.toml", tmp_path / "o")
    assert rc == 0 and not err
    assert _flags(out) == clean_flags
    assert "screen: 1 samples rejected" in out[-1]
    status = pd.read_csv(tmp_path / "o" / "status.csv")
    assert status["rejected"].sum() == 1 and status.loc[9, "rejected"] == 1
    assert np.isfinite(status.filter(like="_statistic")).all().all()


# 2. sample time, units of t, ISO-8601 ------------------------------------------


def test_sample_time_is_checked_against_the_configuration(
    capsys, sim: Path, tmp_path: Path
) -> None:
    cfg = SpacecraftConfig.load(sim / "spacecraft.toml")
    slow = tmp_path / "slow.toml"
    cfg.with_changes(sensors=dataclasses.replace(cfg.sensors, dt=1.0)).save(slow)
    rc, out, err = _diagnose(capsys, sim / "telemetry.csv", slow, tmp_path / "o")
    assert rc == 2 and len(err) == 1 and not (tmp_path / "o" / "events.csv").exists()
    assert "sample time is 0.1 s" in err[0] and "sensors.dt is 1 s" in err[0]
    df = pd.read_csv(sim / "telemetry.csv")
    df["t"] *= 1000.0  # milliseconds
    ms = tmp_path / "ms.csv"
    df.to_csv(ms, index=False)
    rc, out, err = _diagnose(capsys, ms, sim / "spacecraft.toml", tmp_path / "o")
    assert rc == 2 and len(err) == 1 and "must be in seconds" in err[0] and "100 s" in err[0]
    with pytest.raises(TelemetryError, match="sensors.dt is 1 s"):
        diagnose(read_telemetry(sim / "telemetry.csv"), SpacecraftConfig.load(slow))


def test_iso_timestamps_give_the_events_of_seconds(capsys, sim: Path, tmp_path: Path) -> None:
    df = pd.read_csv(sim / "telemetry.csv")
    stamps = pd.Timestamp("2026-03-01T12:00:00Z") + pd.to_timedelta(df["t"], unit="s")
    df["t"] = stamps.dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    iso = tmp_path / "iso.csv"
    df.to_csv(iso, index=False)
    tel = read_telemetry(iso)
    assert tel.epoch is not None and tel.epoch.startswith("2026-03-01T12:00:00")
    ref = read_telemetry(sim / "telemetry.csv")
    np.testing.assert_allclose(tel.t, ref.t, atol=1e-9)
    for p, o in ((iso, "a"), (sim / "telemetry.csv", "b")):
        assert _diagnose(capsys, p, sim / "spacecraft.toml", tmp_path / o)[0] == 0
    a = pd.read_csv(tmp_path / "a" / "events.csv")
    b = pd.read_csv(tmp_path / "b" / "events.csv")
    pd.testing.assert_frame_equal(a, b, check_exact=False, atol=1e-9)
    bad = tmp_path / "bad.csv"
    df.loc[5, "t"] = "2026-03-01T12:00:xx"
    df.to_csv(bad, index=False)
    with pytest.raises(TelemetryError, match=r"row 6, column t: .* ISO-8601"):
        read_telemetry(bad)


# 3. gaps ------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["memmae", "emmae"])
def test_gaps_neither_alarm_nor_abort(capsys, tmp_path: Path, method: str) -> None:
    cfg = SpacecraftConfig.reference()
    healthy = memmae.simulate(memmae.get_scenario("nofault"), cfg, seed=2, duration=200)
    frame = healthy.telemetry_frame()
    for gap in (10.0, 30.0):
        d = frame[(frame.t < 40) | (frame.t >= 40 + gap)]
        p = tmp_path / f"gap{gap:g}.csv"
        d.to_csv(p, index=False)
        r = diagnose(read_telemetry(p), cfg, method)
        assert not r.events, f"gap {gap} s: {r.events}"
        assert r.screen["restarts"] == 1
    # a 600 s gap while a fault bank runs: no abort, the estimators restart
    faulty = memmae.simulate(memmae.get_scenario("detection"), cfg, seed=1, duration=800)
    frame = faulty.telemetry_frame()
    d = frame[(frame.t < 20) | (frame.t >= 620)]
    p = tmp_path / "long.csv"
    d.to_csv(p, index=False)
    cfg_path = tmp_path / "sc.toml"
    cfg.save(cfg_path)
    rc, out, err = _diagnose(capsys, p, cfg_path, tmp_path / "o", "--method", method)
    assert rc == 0 and not err
    assert "RW1 flagged at 15" in out[0] and "1 restarts after gaps" in out[-1]


# 4. outputs never over inputs, all or none ---------------------------------------


@pytest.mark.parametrize("name", ["status.csv", "events.csv"])
def test_telemetry_in_the_output_folder_is_never_overwritten(
    capsys, sim: Path, tmp_path: Path, name: str
) -> None:
    p = tmp_path / name
    p.write_bytes((sim / "telemetry.csv").read_bytes())
    rc, _, err = _diagnose(capsys, p, sim / "spacecraft.toml", tmp_path)
    assert rc == 2 and len(err) == 1 and "would overwrite the input" in err[0]
    assert p.read_bytes() == (sim / "telemetry.csv").read_bytes()


def test_config_in_the_output_folder_is_never_overwritten(
    capsys, sim: Path, tmp_path: Path
) -> None:
    cfg = tmp_path / "report.png"
    cfg.write_bytes((sim / "spacecraft.toml").read_bytes())
    rc, _, err = _diagnose(capsys, sim / "telemetry.csv", cfg, tmp_path)
    assert rc == 2 and "would overwrite the input" in err[0]
    assert cfg.read_bytes() == (sim / "spacecraft.toml").read_bytes()
    # simulate with its spacecraft file in the output folder
    sc = tmp_path / "spacecraft.toml"
    sc.write_bytes((sim / "spacecraft.toml").read_bytes())
    before = sc.read_bytes()
    capsys.readouterr()
    rc = main(
        [
            "simulate",
            "--scenario",
            "nofault",
            "--duration",
            "1",
            "--spacecraft",
            str(sc),
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 2 and "would overwrite the input" in capsys.readouterr().err
    assert sc.read_bytes() == before and not (tmp_path / "telemetry.csv").exists()


def test_a_failed_write_leaves_no_partial_output(
    capsys, sim: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import memmae.plots

    def broken(*_args, **_kw):
        raise OSError(28, "No space left on device", "report.png")

    monkeypatch.setattr(memmae.plots, "plot_diagnosis", broken)
    out = tmp_path / "o"
    out.mkdir()
    (out / "events.csv").write_text("old events\n")
    rc, _, err = _diagnose(capsys, sim / "telemetry.csv", sim / "spacecraft.toml", out)
    assert rc == 2 and err == ["memmae: error: report.png: No space left on device"]
    assert sorted(p.name for p in out.iterdir()) == ["events.csv"]
    assert (out / "events.csv").read_text() == "old events\n"


# 5. campaign resume checks what it resumes ------------------------------------


def test_resume_refuses_other_parameters(tmp_path: Path) -> None:
    from memmae import campaign

    campaign.run(3, seed=3, methods=("memmae",), workers=1, out=tmp_path, chunk=2)
    for kwargs, key in (
        ({"seed": 4}, "seed = 3, not 4"),
        ({"methods": ("memmae", "emmae")}, "methods = memmae, not memmae,emmae"),
        ({"runs": 2}, "runs = 3, not 2"),
    ):
        args = {"runs": 3, "seed": 3, "methods": ("memmae",), **kwargs}
        with pytest.raises(InputError, match=key):
            campaign.run(workers=1, out=tmp_path, chunk=2, resume=True, **args)
    # the same parameters resume without recomputing
    seen: list[int] = []
    campaign.run(
        3,
        seed=3,
        methods=("memmae",),
        workers=1,
        out=tmp_path,
        chunk=2,
        resume=True,
        on_chunk=seen.append,
    )
    assert seen == []
    # chunks computed by a build with the other filter scalar are not mixed in
    import json

    import memmae

    params = json.loads((tmp_path / "campaign.json").read_text())
    other = "f32" if memmae.FILTER_SCALAR == "f64" else "f64"
    params["filter_scalar"] = other
    (tmp_path / "campaign.json").write_text(json.dumps(params))
    with pytest.raises(InputError, match=f"filter_scalar = {other}, not {memmae.FILTER_SCALAR}"):
        campaign.run(3, seed=3, methods=("memmae",), workers=1, out=tmp_path, chunk=2, resume=True)
    (tmp_path / "campaign.json").unlink()
    with pytest.raises(InputError, match="no campaign.json"):
        campaign.run(3, seed=3, methods=("memmae",), workers=1, out=tmp_path, chunk=2, resume=True)


def test_an_interrupted_campaign_on_disk_only_resumes_to_the_same_table(tmp_path: Path) -> None:
    # the command line's way (collect=False): no rows in memory, an
    # interruption keeps the finished parts, the resume computes the rest
    import pandas as pd
    from memmae import campaign

    class Stop(Exception):
        pass

    def stop_after_first(start: int) -> None:
        if start > 0:
            raise Stop

    args = {"seed": 3, "methods": ("memmae",), "workers": 1, "chunk": 2}
    with pytest.raises(Stop):
        campaign.run(6, out=tmp_path, collect=False, on_chunk=stop_after_first, **args)
    assert not (tmp_path / "runs.parquet").exists()
    done = sorted(p.name for p in (tmp_path / "parts").iterdir())
    assert done == ["chunk-000000000.parquet", "chunk-000000002.parquet"]
    seen: list[int] = []
    kept = campaign.run(6, out=tmp_path, collect=False, resume=True, on_chunk=seen.append, **args)
    assert kept is None and seen == [4]
    reference = campaign.run(6, **args)
    cols = [c for c in reference.columns if c != "cpu_s"]  # measured, not computed
    pd.testing.assert_frame_equal(reference[cols], pd.read_parquet(tmp_path / "runs.parquet")[cols])


# 6. malformed columns --------------------------------------------------------------


def test_duplicated_boolean_and_empty_columns_are_one_line_errors(
    sim: Path, tmp_path: Path
) -> None:
    text = (sim / "telemetry.csv").read_text().splitlines()
    header = text[0].split(",")
    header[header.index("rw2_speed")] = "rw1_speed"
    dup = tmp_path / "dup.csv"
    dup.write_text("\n".join([",".join(header), *text[1:20]]) + "\n")
    with pytest.raises(TelemetryError, match="column rw1_speed appears twice"):
        read_telemetry(dup)
    df = pd.read_csv(sim / "telemetry.csv").head(50)
    b = df.copy()
    b["rw1_speed"] = b["rw1_speed"] > 0
    bp = tmp_path / "bool.parquet"
    b.to_parquet(bp)
    with pytest.raises(TelemetryError, match="column rw1_speed: boolean values"):
        read_telemetry(bp)
    n = df.copy()
    n["rw3_speed"] = np.nan
    for suffix in (".csv", ".parquet"):
        p = tmp_path / f"nan{suffix}"
        n.to_csv(p, index=False) if suffix == ".csv" else n.to_parquet(p)
        with pytest.raises(TelemetryError, match="column rw3_speed: no value in any row"):
            read_telemetry(p)


# 7. the detector table applies ----------------------------------------------------


def test_the_configurations_detector_table_applies() -> None:
    cfg = SpacecraftConfig.reference()
    tuned = cfg.with_changes(detector={"false_alarm_rate": 1.0})
    run = memmae.simulate(memmae.get_scenario("nofault"), cfg, seed=0, duration=2)
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    default = memmae.Memmae(cfg).run(*args)["threshold"]
    table = memmae.Memmae(tuned).run(*args)["threshold"]
    keyword = memmae.Memmae(cfg, false_alarm_rate=1.0).run(*args)["threshold"]
    assert (table < default).all() and np.array_equal(table, keyword)


# messages ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "needle"),
    [
        (
            "[spacecraft]\ninertia = [[1e20, 0, 0], [0, 12, 0], [0, 0, 8]]\n",
            "spacecraft.inertia: principal moments must be in [1e-5, 1e9] kg m^2",
        ),
        (
            "[[wheels]]\naxis = [1, 0, 0]\nviscous = 1e300\n"
            "[[wheels]]\naxis = [0, 1, 0]\n[[wheels]]\naxis = [0, 0, 1]\n",
            "wheels[1].viscous: must be in [0, 0.1] N m s/rad",
        ),
        ("[detector]\nconfirm_samples = 2.5\n", "detector.confirm_samples: must be a whole number"),
        ("[detector]\nconfirm_samples = -1\n", "detector.confirm_samples: must be a whole number"),
        (
            "[detector]\nconfirm_samples = 1099511627776\n",
            "detector.confirm_samples: must be a whole number",
        ),
        ("[sensors]\ndt = 1e-9\n", "sensors.dt: must be in [1e-4, 100] s"),
        ("[sensors]\nstuck_samples = 1\n", "sensors.stuck_samples: must be 0 (off) or a whole"),
    ],
)
def test_bad_configuration_values_name_the_key_and_range(
    capsys, sim: Path, tmp_path: Path, table: str, needle: str
) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(table)
    rc, _, err = _diagnose(capsys, sim / "telemetry.csv", cfg, tmp_path / "o")
    assert rc == 2 and len(err) == 1 and needle in err[0], err


def test_numerical_and_input_failures_name_file_row_and_time(sim: Path) -> None:
    tel = read_telemetry(sim / "telemetry.csv")
    cmd = tel.cmd.copy()
    cmd[5, 0] = np.inf
    bad = dataclasses.replace(tel, cmd=cmd)
    with pytest.raises(InputError, match=r"telemetry.csv: row 6 \(t = 0.5 s\): wheel_cmds"):
        diagnose(bad, SpacecraftConfig.load(sim / "spacecraft.toml"))
    # the chunked reader numbers rows in the file, not in the chunk
    chunks = list(iter_telemetry(sim / "telemetry.csv", chunk_rows=400))
    assert [c.first_row for c in chunks] == [1, 401, 801, 1201]
    est = memmae.Memmae(SpacecraftConfig.load(sim / "spacecraft.toml"))
    c = chunks[1]
    cmd = c.cmd.copy()
    cmd[2, 1] = np.nan
    with pytest.raises(InputError, match=r"row 403 \(t = 40.2 s\)"):
        est.run(c.t, c.gyro, c.wheel_speed, cmd, first_row=c.first_row)


def test_option_prefixes_and_false_alarm_setting_work(capsys, sim: Path, tmp_path: Path) -> None:
    rc, out, err = _diagnose(
        capsys, sim / "telemetry.csv", sim / "spacecraft.toml", tmp_path, "--false-alarm", "0.05"
    )
    assert rc == 0 and not err and _flags(out)


def test_a_closed_pipe_is_quiet(sim: Path, tmp_path: Path) -> None:
    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run(
            [
                sys.executable,
                "-m",
                "memmae",
                "diagnose",
                str(sim / "telemetry.csv"),
                "--config",
                str(sim / "spacecraft.toml"),
                "--out",
                str(tmp_path),
            ],
            stdout=w,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )
    finally:
        os.close(w)
    assert p.returncode == 141 and p.stderr == "", p.stderr
    assert (tmp_path / "events.csv").exists()  # the work is done before printing


def test_dask_missing_or_unreachable_is_one_line(
    capsys, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from memmae.campaign import executors

    monkeypatch.setitem(sys.modules, "distributed", None)
    rc = main(
        ["campaign", "--runs", "1", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "pip install 'memmae[cluster]'" in err[0]
    monkeypatch.delitem(sys.modules, "distributed")
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT", 1.0)
    rc = main(
        ["campaign", "--runs", "1", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9 within 1 s" in err[0]


@pytest.mark.parametrize("method", ["memmae", "emmae"])
def test_run_accepts_what_step_accepts(method: str) -> None:
    cfg = SpacecraftConfig.reference()
    run = memmae.simulate(memmae.get_scenario("comparison"), cfg, seed=0, duration=3)
    ref = memmae.make_estimator(cfg, method).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    # float32 (rounded inputs), ints, lists, pandas objects: converted once
    variants = [
        (
            run.t.astype(np.float32),
            run.gyro.astype(np.float32),
            run.wheel_speed.astype(np.float32),
            run.cmd.astype(np.float32),
        ),
        (
            pd.Series(run.t),
            pd.DataFrame(run.gyro),
            pd.DataFrame(run.wheel_speed),
            pd.DataFrame(run.cmd),
        ),
        (run.t.tolist(), run.gyro.tolist(), run.wheel_speed.tolist(), run.cmd.tolist()),
    ]
    for k, args in enumerate(variants):
        got = memmae.make_estimator(cfg, method).run(*args)
        if k == 0:
            as64 = [np.asarray(a, dtype=np.float64) for a in args]
            again = memmae.make_estimator(cfg, method).run(*as64)
            assert got["statistic"].tobytes() == again["statistic"].tobytes()
        else:
            assert got["mode"].tobytes() == ref["mode"].tobytes()
            assert np.array_equal(got["fused_state"], ref["fused_state"], equal_nan=True)
    ints = memmae.make_estimator(cfg, method).run(
        np.arange(5),
        np.zeros((5, 3), int),
        np.ones((5, 3), int) * np.arange(5)[:, None],
        np.zeros((5, 3), int),
    )
    assert ints["t"].dtype == np.float64 and len(ints["t"]) == 5
    with pytest.raises(InputError, match="gyro: expected an array of numbers"):
        memmae.make_estimator(cfg, method).run(
            run.t, [["a", "b", "c"]] * len(run.t), run.wheel_speed, run.cmd
        )


def test_config_errors_are_config_errors() -> None:
    with pytest.raises(
        ConfigError, match=r"^stuck_samples: must be 0 \(off\) or a whole number from 2"
    ):
        memmae.Memmae(SpacecraftConfig.reference(), stuck_samples=1)
    with pytest.raises(ConfigError, match="gyro_range"):
        memmae.Emmae(SpacecraftConfig.reference(), gyro_range=-1.0)


def test_a_file_in_chunks_gives_the_whole_files_results(sim: Path, tmp_path: Path) -> None:
    cfg = SpacecraftConfig.load(sim / "spacecraft.toml")
    whole = diagnose(read_telemetry(sim / "telemetry.csv", dt=cfg.sensors.dt), cfg)
    chunked = memmae.diagnose_file(
        sim / "telemetry.csv", cfg, tmp_path, chunk_rows=137, plot_points=100
    )
    assert chunked.events == whole.events
    assert chunked.rows == len(whole.telemetry) and chunked.stride > 1
    assert len(chunked.status) <= 2 * 100 + 137
    written = pd.read_csv(tmp_path / "status.csv")
    expected = pd.read_csv(io.StringIO(whole.status.to_csv(index=False)))
    pd.testing.assert_frame_equal(written, expected)


def test_a_soak_run_accounts_for_every_defect_and_fdir_stays_still() -> None:
    from memmae.soak import soak_run

    r = soak_run(seed=5, index=0, fdir=True)
    inj, cnt = r["injected"], r["counted"]
    assert r["false_alarms"] == 0 and r["reconfigurations"] == 0
    assert r["nonfinite_statistic"] == 0
    assert inj["spikes"] == cnt["out_of_range"] + cnt["jumps"] > 0
    assert inj["stuck_rejections"] == cnt["stuck"] > 0
    assert inj["gap_restarts"] + inj["dropout_restarts"] + inj["stuck_restarts"] == cnt["restarts"]
