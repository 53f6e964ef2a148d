"""Monte Carlo campaigns: local == Dask, a killed worker, resume, summary by hand."""

from __future__ import annotations

import contextlib
import json
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from memmae import InputError, campaign


@contextlib.contextmanager
def _local_cluster() -> Iterator[Any]:
    """A two-process Dask cluster on loopback, and its client."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    cols = [c for c in a.columns if c != "cpu_s"]  # CPU time is measured, not computed
    pd.testing.assert_frame_equal(a[cols], b[cols])


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("local")
    return campaign.run(12, seed=3, workers=2, out=out, chunk=3)


def test_generator_is_deterministic_and_covers_the_ranges() -> None:
    assert campaign.generate(5, 17) == campaign.generate(5, 17)
    specs = [campaign.generate(1, i) for i in range(300)]
    kinds = {f.kind for s in specs for f in s.scenario.faults}
    assert kinds == {"dead", "gain", "viscous", "coulomb", "bias"}
    assert {s.preset for s in specs} == {"reference", "pyramid4"}
    assert {len({f.wheel for f in s.scenario.faults}) for s in specs} == {0, 1, 2}
    assert any(len(s.scenario.faults) > len({f.wheel for f in s.scenario.faults}) for s in specs)
    for s in specs:
        for f in s.scenario.faults:
            if f.kind == "gain":
                assert 0 <= f.magnitude <= 0.7
            if f.kind == "bias":
                assert 0.005 <= abs(f.magnitude) <= 0.05
        assert all(0.9 <= v <= 1.1 for v in s.inertia_scale)
        assert all(-0.5 <= v <= 0.5 for v in s.friction_error)
        # faults lasting to the end, long healthy runs
    assert any(f.end is None for s in specs for f in s.scenario.faults)
    long = [s for s in specs if s.scenario.duration == campaign.LONG_DURATION]
    assert long and all(not s.scenario.faults for s in long)


def test_local_table_has_one_row_per_run_and_method(reference: pd.DataFrame) -> None:
    assert len(reference) == 24
    assert sorted(set(zip(reference.run, reference.method, strict=False))) == [
        (i, m) for i in range(12) for m in ("emmae", "memmae")
    ]


def test_dask_cluster_gives_the_same_table(reference: pd.DataFrame, tmp_path: Path) -> None:
    with _local_cluster() as client:
        frame = campaign.run(12, seed=3, scheduler=client, out=tmp_path, chunk=3)
    _same(reference, frame)
    _same(reference, pd.read_parquet(tmp_path / "runs.parquet"))


def test_a_killed_worker_loses_and_duplicates_nothing(
    reference: pd.DataFrame, tmp_path: Path
) -> None:
    with _local_cluster() as client:
        killed = []

        def kill_one(start: int) -> None:
            if not killed:
                pids = client.run(os.getpid)
                addr, pid = sorted(pids.items())[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(addr)

        frame = campaign.run(12, seed=3, scheduler=client, out=tmp_path, chunk=3, on_chunk=kill_one)
    assert killed
    assert len(frame) == 24 and not frame.duplicated(["run", "method"]).any()
    _same(reference, frame)


def test_resume_after_interruption_recomputes_nothing_done(
    reference: pd.DataFrame, tmp_path: Path
) -> None:
    stored: list[int] = []

    def stop_after_two(start: int) -> None:
        stored.append(start)
        if len(stored) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        campaign.run(12, seed=3, workers=1, out=tmp_path, chunk=3, on_chunk=stop_after_two)
    parts = sorted(p.name for p in (tmp_path / "parts").glob("chunk-*.parquet"))
    assert len(parts) == 2
    recomputed: list[int] = []
    frame = campaign.run(
        12, seed=3, workers=2, out=tmp_path, chunk=3, resume=True, on_chunk=recomputed.append
    )
    assert sorted(recomputed) == sorted({0, 3, 6, 9} - set(stored))
    _same(reference, frame)


def test_faults_flagged_late_after_the_allowance_ideal_are_counted() -> None:
    def fault(delay: float | None, allowed: float | None) -> dict[str, Any]:
        return {
            "wheel": 1,
            "kind": "bias",
            "magnitude": 0.01,
            "delay": delay,
            "cause_true": "bias",
            "cause_decided": "bias",
            "observability": 50.0,
            "observability_class": "observable",
            "observability_literal_class": "observable",
            "persistent": True,
            "allowance_ideal_delay": allowed,
        }

    faults = [
        fault(3.0, 1.5),  # 1.5 s after: late
        fault(2.4, 1.5),  # 0.9 s after: not
        fault(0.2, 0.3),  # before it (noise that pointed the fault's way)
        fault(9.0, None),  # no ideal (runs of older versions): not counted
        fault(None, 0.5),  # missed: not a delay
    ]
    frame = pd.DataFrame(
        [
            {
                "run": 0,
                "method": "memmae",
                "faults": json.dumps(faults),
                "roc": "[]",
                "false_alarms": 0,
                "healthy_hours": 0.1,
                "isolation_accuracy": 1.0,
                "cpu_s": 1.0,
                "ekf_steps": 1,
            }
        ]
    )
    obs = campaign.summarize(frame)["methods"]["memmae"]["by_observability"]["observable"]
    assert obs["late_after_allowance_ideal"] == 1
    assert obs["allowance_ideal_median_delay"] == pytest.approx(1.5)


def test_summary_matches_hand_computation() -> None:
    def fault(
        wheel,
        kind,
        delay,
        true,
        decided,
        score,
        persistent=False,
        clears=0,
        reflags=0,
        m=0,
        ideal=None,
        allowed=None,
    ):
        cls = "observable" if score >= 10 else "marginal" if score >= 3 else "unobservable"
        lit = "observable" if kind == "gain" and delay is None else cls  # held at rest
        return {
            "wheel": wheel,
            "kind": kind,
            "magnitude": m,
            "delay": delay,
            "cause_true": true,
            "cause_decided": decided,
            "observability": score,
            "observability_class": cls,
            "observability_literal_class": lit,
            "persistent": persistent,
            "clears_while_active": clears,
            "reflags": reflags,
            "ideal_delay": ideal,
            "allowance_ideal_delay": allowed,
        }

    f1 = [
        fault(
            1,
            "dead",
            0.2,
            "K",
            "K",
            50.0,
            persistent=True,
            clears=1,
            reflags=1,
            ideal=0.1,
            allowed=0.4,
        ),
        fault(2, "bias", None, "bias", None, 2.0, m=-0.004),
        dict(fault(3, "gain", 0.4, "K", "K", 12.0, m=0.5, ideal=0.3, allowed=2.4), rest_share=0.9),
    ]
    f2 = [
        fault(3, "dead", 0.6, "K", "c|bias", 5.0, persistent=True, ideal=0.5),
        dict(
            fault(1, "bias", 1.0, "bias", "bias", 30.0, m=0.02),
            flagged_at_end=True,
            clear_delay=0.5,
            excited_after_end=True,
        ),
        dict(
            fault(2, "gain", None, "K", None, 1.0, m=0.6),
            flagged_at_end=True,
            clear_delay=4.0,
            excited_after_end=False,  # its late clear is not due
        ),
    ]
    roc1 = [{"false_alarm_rate_setting": 1e-4, "detected": 2, "false_alarms": 0}]
    roc2 = [{"false_alarm_rate_setting": 1e-4, "detected": 2, "false_alarms": 1}]
    frame = pd.DataFrame(
        [
            {
                "run": 0,
                "method": "memmae",
                "faults": json.dumps(f1),
                "roc": json.dumps(roc1),
                "false_alarms": 0,
                "healthy_hours": 0.25,
                "isolation_accuracy": 0.9,
                "cpu_s": 1.0,
                "ekf_steps": 10,
            },
            {
                "run": 1,
                "method": "memmae",
                "faults": json.dumps(f2),
                "roc": json.dumps(roc2),
                "false_alarms": 1,
                "healthy_hours": 0.25,
                "isolation_accuracy": 0.7,
                "cpu_s": 3.0,
                "ekf_steps": 30,
            },
        ]
    )
    s = campaign.summarize(frame)["methods"]["memmae"]
    assert s["false_alarms"] == 1 and s["healthy_hours"] == pytest.approx(0.5)
    assert s["false_alarms_per_hour"] == pytest.approx(1 / 0.5)
    assert s["isolation_accuracy"] == pytest.approx(0.8)
    allk = s["by_kind"]["all"]
    assert allk["faults"] == 6 and allk["detection_rate"] == pytest.approx(4 / 6)
    assert allk["median_delay"] == pytest.approx(0.5)
    assert allk["p95_delay"] == pytest.approx(0.6 + 0.85 * 0.4)  # numpy linear interpolation
    assert allk["cause_accuracy"] == pytest.approx(3 / 4)
    assert allk["cause_ambiguous"] == pytest.approx(1 / 4)
    assert s["by_kind"]["dead"]["detection_rate"] == 1.0
    assert s["by_kind"]["bias"]["detection_rate"] == pytest.approx(0.5)
    obs = s["by_observability"]
    assert obs["observable"]["faults"] == 3 and obs["observable"]["detection_rate"] == 1.0
    assert obs["observable"]["median_delay"] == pytest.approx(0.4)
    # the ideal delays of the detected observable faults the ideal step 1
    # reaches (the bias at 1.0 s has none): 0.1 and 0.3
    assert obs["observable"]["ideal_median_delay"] == pytest.approx(0.2)
    assert obs["observable"]["ideal_p95_delay"] == pytest.approx(0.1 + 0.95 * 0.2)
    # and those the ideal step 1 that knows friction only to the allowance
    # reaches (the marginal dead wheel's is absent: runs of older versions)
    assert obs["observable"]["allowance_ideal_median_delay"] == pytest.approx(1.4)
    assert obs["observable"]["allowance_ideal_p95_delay"] == pytest.approx(0.4 + 0.95 * 2.0)
    # flagged more than 1 s after that ideal: none (0.2 s against 0.4 s,
    # 0.4 s against 2.4 s; the bias has none)
    assert obs["observable"]["late_after_allowance_ideal"] == 0
    assert obs["marginal"] == {
        "faults": 1,
        "detection_rate": 1.0,
        "median_delay": 0.6,
        "p95_delay": 0.6,
        "ideal_median_delay": 0.5,
        "ideal_p95_delay": 0.5,
        "allowance_ideal_median_delay": None,
        "allowance_ideal_p95_delay": None,
        "late_after_allowance_ideal": 0,
    }
    assert obs["unobservable"]["faults"] == 2 and obs["unobservable"]["detection_rate"] == 0.0
    assert s["ended"] == {
        "faults": 4,
        "flagged_at_end": 2,
        "cleared": 2,
        "cleared_within_3s": 1,
        "median_clear_delay": pytest.approx(2.25),
        "p95_clear_delay": pytest.approx(0.5 + 0.95 * 3.5),
        "flagged_at_end_excited": 1,
        "excited_cleared_within_3s": 1,
    }
    # the missed gain fault on a resting wheel is observable only without
    # the stiction allowance
    literal = s["by_observability_literal"]
    assert literal["observable"]["faults"] == 4
    assert literal["observable"]["detection_rate"] == pytest.approx(3 / 4)
    assert literal["unobservable"]["faults"] == 1
    # the resting gain fault is left out of the moving-wheel figure
    moving = s["observable_moving"]
    assert moving["faults"] == 2 and moving["median_delay"] == pytest.approx(0.6)
    assert s["persistent"] == {"faults": 2, "detected": 2, "clears_while_active": 1, "reflags": 1}
    # gain: alpha 0.5 found, 0.6 missed -> 1/2 at alpha <= 0.6 but 1/1 at <= 0.5
    assert s["min_detectable"]["gain"] == pytest.approx(0.5)
    # bias: 0.02 found, 0.004 missed
    assert s["min_detectable"]["bias"] == pytest.approx(0.02)
    assert s["min_detectable"]["viscous"] is None
    assert s["roc"] == [
        {"false_alarm_rate_setting": 1e-4, "detection_rate": 4 / 6, "false_alarms_per_hour": 2.0}
    ]


def test_campaign_cli_writes_outputs(tmp_path: Path) -> None:
    from memmae.cli import main

    assert main(["campaign", "--runs", "4", "--workers", "1", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "runs.parquet").exists() and (tmp_path / "summary.png").exists()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["methods"]) == {"memmae", "emmae"}


def test_diagnosis_metrics_by_hand() -> None:
    from memmae.config import SpacecraftConfig
    from memmae.metrics import cause_correct, separable, size_error
    from memmae.scenarios import FaultSpec

    wheel = SpacecraftConfig.reference().wheels[0]
    t = np.arange(0.0, 10.0, 1.0)
    f = FaultSpec(1, "coulomb", 0.0, None, 0.02)
    steady = separable(t, f, wheel, np.full(10, 50.0), np.full(10, 0.01))
    assert steady == {"K|bias": False, "c|bias": False, "b|c": False, "b|bias": False}
    moving = separable(t, f, wheel, np.linspace(-50, 50, 10), np.linspace(-0.1, 0.1, 10))
    assert moving == {"K|bias": True, "c|bias": True, "b|c": True, "b|bias": True}
    # a pair counts only while the truth cannot separate it
    assert cause_correct("c|bias", "c", steady) and not cause_correct("c|bias", "c", moving)
    assert cause_correct("c", "c", moving) and not cause_correct("bias", "c", steady)
    assert not cause_correct("K|b|c", "c", steady) and not cause_correct(None, "c", steady)
    # sizes: K ratio absolute, friction and bias relative, within two sigmas
    gain = FaultSpec(1, "gain", 0.0, None, 0.4)
    err, inside = size_error(gain, wheel, 0.41 * wheel.motor_constant, 0.004, 0.2)
    assert err == pytest.approx(0.01) and inside  # 2 sigma = 0.2 in ratio
    err, inside = size_error(FaultSpec(1, "dead", 0.0), wheel, 0.002, 1e-4, 0.2)
    assert err == pytest.approx(0.05) and not inside
    err, inside = size_error(f, wheel, 0.018, 0.002, 0.1)
    assert err == pytest.approx(0.1) and inside
    # a Coulomb rise of 4e-3 with friction known to 50 %: below 5 x 0.5 x 2e-3, not sized
    assert size_error(FaultSpec(1, "coulomb", 0.0, None, 0.006), wheel, 0.006, 1e-4, 0.5) == (
        None,
        None,
    )


def test_fdir_campaign_reports_pointing_with_and_without_recovery(tmp_path) -> None:
    import json

    from memmae import campaign

    frame = campaign.run(
        6, seed=7, methods=("memmae", "emmae"), workers=1, out=tmp_path, chunk=3, fdir=True
    )
    summary = campaign.write_outputs(frame, tmp_path)
    f = summary["fdir"]
    faults = [x for s in frame[frame.method == "memmae"]["faults"] for x in json.loads(s)]
    assert f["faults"] == len(faults) > 0
    for x in faults:
        assert x["pointing_rms_deg_with_fdir"] >= 0 and x["pointing_rms_deg_without_fdir"] >= 0
    emmae = [x for s in frame[frame.method == "emmae"]["faults"] for x in json.loads(s)]
    assert all("pointing_rms_deg_with_fdir" not in x for x in emmae)
    assert 0.0 <= f["better_with_share"] <= 1.0
    assert json.loads((tmp_path / "campaign.json").read_text())["fdir"] is True


def test_a_campaign_on_disk_only_gives_the_same_table_and_summary(
    reference: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # collect=False (the command line's way): no rows kept, runs.parquet
    # streamed from the parts, the summary accumulated from it in slices
    assert campaign.run(12, seed=3, workers=2, out=tmp_path, chunk=3, collect=False) is None
    on_disk = pd.read_parquet(tmp_path / "runs.parquet")
    _same(reference, on_disk)
    assert reference.max_delay.isna().any() and reference.max_delay.notna().any()
    monkeypatch.setattr(campaign.summary, "BATCH_ROWS", 5)  # several slices, uneven
    streamed = campaign.write_outputs_from(tmp_path)
    expected = campaign.summarize(reference)
    for s in (streamed, expected):
        for m in s["methods"].values():
            m.pop("cpu_s_per_run")  # measured, not computed
    assert streamed == expected
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 12
    assert (tmp_path / "summary.png").stat().st_size > 0
    with pytest.raises(InputError, match="collect: False .* needs out"):
        campaign.run(2, seed=3, workers=1, collect=False)


def test_a_fault_ending_under_3_s_before_the_run_ends_is_not_due_to_clear() -> None:
    # whether it clears within 3 s of its end cannot be seen, so it is
    # neither counted as excited after its end nor as cleared late
    import memmae
    from memmae import FaultSpec, Maneuver, Scenario
    from memmae.campaign.evaluation import _truth
    from memmae.config import SpacecraftConfig
    from memmae.metrics import sample_interval

    plant = SpacecraftConfig.reference()
    faults = (FaultSpec(1, "bias", 10.0, 25.0, 0.01), FaultSpec(2, "bias", 10.0, 28.5, 0.01))
    run = memmae.simulate(Scenario("ends", Maneuver("sinusoidal"), faults, 30.0), plant, seed=3)
    assert run.t[-1] < faults[1].end + 3.0
    dt = sample_interval(run.t)
    due, late = (_truth(run, plant, f, 6.0, dt)["excited_after_end"] for f in faults)
    assert due is True and late is None
