"""The paper's claims (issue: reproduce), on the default seed and five others."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from memmae.cli import main
from memmae.reproduce import reproduce

SEEDS = [0, 1, 2, 3, 4, 5]
#: Table 3 and the diagnosis scenario on seeds 0-9 (issue: detection).
TEN_SEEDS = list(range(10))


@pytest.mark.parametrize("seed", SEEDS)
def test_slew_claim(seed: int) -> None:
    m = reproduce("slew", seed=seed, figures=False)
    assert m["settle_time"] is not None and m["settle_time"] < 30.0
    assert m["peak_wheel_rpm"] < 2500.0
    assert m["final_error_deg"] < 0.5


@pytest.mark.parametrize("seed", TEN_SEEDS)
def test_detection_claim(seed: int) -> None:
    m = reproduce("detection", seed=seed, figures=False)["methods"]["memmae"]
    assert len(m["events"]) == 4
    for ev in m["events"]:
        assert ev["isolated"], ev
        # RW1 included: its command at 15 s is 0.018 N m, 2.5 noise floors a sample
        assert ev["delay"] is not None and ev["delay"] < 1.0, ev
        assert ev["cleared_at"] is not None and ev["cleared_at"] - ev["end"] <= 2.0, ev
    assert m["false_alarms"] == 0
    assert m["max_delay"] < 1.0


@pytest.mark.parametrize("seed", TEN_SEEDS)
def test_diagnosis_claim(seed: int) -> None:
    m = reproduce("diagnosis", seed=seed, figures=False)["methods"]["memmae"]
    assert m["events"][0]["flagged_at"]["1"] is not None
    assert m["events"][0]["delay"] <= 2.0  # the paper: found in 2 s
    assert m["cause"] == "b"
    assert m["cause_probability"] > 0.9
    assert abs(m["estimate"] - 4e-4) < 0.2 * 4e-4
    assert m["false_alarms"] == 0


@pytest.mark.parametrize("seed", SEEDS)
def test_comparison_claim(seed: int) -> None:
    methods = reproduce("comparison", seed=seed, figures=False)["methods"]
    mem, emm = methods["memmae"], methods["emmae"]
    single, double = mem["events"]
    assert single["flagged_at"]["1"] is not None
    assert double["flagged_at"]["2"] is not None and double["flagged_at"]["3"] is not None
    assert emm["max_simultaneous"] <= 1
    assert not emm["events"][1]["isolated"]
    for ev in (single, double):
        assert {d["cause"] for d in ev["diagnosis"].values()} == {"K"}, ev
    # MEMMAE runs far fewer EKF steps than EMMAE on the same run
    assert mem["ekf_steps"] < emm["ekf_steps"]


def test_reproduce_all_writes_metrics_figures_and_report(tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    assert main(["reproduce", "all", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "report.md").read_text()
    for heading in ("## Slew", "## Detection", "## Diagnosis", "## EMMAE vs MEMMAE"):
        assert heading in report
    assert "17.60 s" in report and "14.5 s" in report
    for name in ("slew", "detection", "diagnosis", "comparison"):
        metrics = json.loads((tmp_path / name / "metrics.json").read_text())
        assert metrics["scenario"] == name and metrics["seed"] == 0
        assert metrics["figures"]
        for fig in metrics["figures"]:
            img = mpimg.imread(tmp_path / name / fig)
            # a real plot: many distinct pixel values, not a blank canvas
            assert img.shape[0] > 200 and img.shape[1] > 400
            assert np.unique(img.reshape(-1, img.shape[-1]), axis=0).shape[0] > 50
            assert img[..., :3].std() > 0.05
            # its series: at least two of the line colours drawn (a fault-mode
            # panel: the truth in grey and the method's flags)
            colours = [f"C{k}" for k in range(6)] + ["0.6"]
            assert sum(_drawn(img, c) for c in colours) >= 2, fig


def _drawn(img: np.ndarray, colour: str, pixels: int = 200) -> bool:
    """Whether at least ``pixels`` pixels are drawn in ``colour``."""
    import matplotlib.colors as mcolors

    rgb = np.array(mcolors.to_rgb(colour))
    return int((np.abs(img[..., :3] - rgb) < 0.02).all(axis=-1).sum()) >= pixels


def test_reproduce_rejects_unknown_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "landing", "--out", "x"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_reproduce_fdir_writes_the_cases_and_meets_the_claims(tmp_path: Path) -> None:
    import json

    import matplotlib.image as mpimg
    from memmae.cli import main

    assert main(["reproduce", "fdir", "--out", str(tmp_path)]) == 0
    m = json.loads((tmp_path / "fdir" / "metrics.json").read_text())
    for case in ("pyramid_dead", "gain", "viscous"):
        for run in ("healthy", "with_fdir", "without_fdir"):
            assert set(m[case][run]) == {
                "settle_time",
                "peak_error_deg",
                "rms_error_deg",
                "peak_wheel_rpm",
            }
        img = mpimg.imread(tmp_path / "fdir" / f"{case}.png")
        # healthy, with and without recovery, and the wheels' commands
        for colour in ("0.5", "tab:green", "tab:red", "C0", "C1", "C2"):
            assert _drawn(img, colour), (case, colour)
    dead, gain, visc = m["pyramid_dead"], m["gain"], m["viscous"]
    # a wheel dead mid-slew: taken out once, settles within 1.3 x the healthy slew
    assert [(r["wheel"], r["action"]) for r in dead["reconfigurations"]] == [(1, "excluded")]
    assert dead["with_fdir"]["settle_time"] <= 1.3 * dead["healthy"]["settle_time"]
    assert dead["without_fdir"]["settle_time"] is None or (
        dead["without_fdir"]["settle_time"] > 2 * dead["with_fdir"]["settle_time"]
    )
    # a weak motor: weighted, pointing as good as healthy (within 1.5 x RMS);
    # on the redundant pyramid it may be taken out for the sample or two its
    # cause set is still unresolved (all four causes) before K is sized
    actions = [(r["wheel"], r["action"]) for r in gain["reconfigurations"]]
    assert actions[-1] == (2, "weighted") and set(actions[:-1]) <= {(2, "excluded")}
    assert len(actions) <= 2
    assert gain["with_fdir"]["rms_error_deg"] <= 1.5 * gain["healthy"]["rms_error_deg"]
    assert gain["without_fdir"]["rms_error_deg"] > 2 * gain["with_fdir"]["rms_error_deg"]
    # viscous friction: fed forward
    assert [(r["wheel"], r["action"]) for r in visc["reconfigurations"]] == [(1, "friction")]
    report = (tmp_path / "report.md").read_text() if (tmp_path / "report.md").exists() else ""
    assert "Recovery after isolation" in report
