"""Every figure checked for what it shows, from its pixels: each wheel's
colour drawn in the data and in a legend right of the axes, the truth and
each method in the fault-mode figure, every panel of the campaign summary."""

from __future__ import annotations

from pathlib import Path

import matplotlib.colors as mcolors
import matplotlib.image as mimage
import memmae
import numpy as np
import pytest
from memmae.cli import main
from memmae.plots import CAUSE_STYLES, fault_mode_labels, wheel_colour


def _pixels(img: np.ndarray, colour: str, tol: float = 0.02) -> np.ndarray:
    """Mask of the pixels drawn in ``colour``."""
    rgb = np.array(mcolors.to_rgb(colour))
    return (np.abs(img[..., :3] - rgb) < tol).all(axis=-1)


def _columns(mask: np.ndarray) -> np.ndarray:
    """Column positions (fraction of the width) holding pixels of the mask."""
    return np.flatnonzero(mask.any(axis=0)) / mask.shape[1]


@pytest.fixture(scope="module")
def comparison(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("cmp")
    assert main(["simulate", "--scenario", "comparison", "--seed", "0", "--out", str(d / "s")]) == 0
    for method in ("memmae", "emmae"):
        argv = ["diagnose", str(d / "s" / "telemetry.csv"), "--config", "reference"]
        assert main([*argv, "--method", method, "--out", str(d / method)]) == 0
    return d


@pytest.mark.parametrize("method", ["memmae", "emmae"])
def test_the_report_draws_each_wheel_in_its_colour_with_legends_outside(
    comparison: Path, method: str
) -> None:
    img = mimage.imread(comparison / method / "report.png")
    height, width = img.shape[:2]
    assert width > height * 0.8  # room for the legends beside the data
    # the axes' right spine: the rightmost column that is black over half the height
    black = _pixels(img, "black", 0.05).mean(axis=0)
    spine = np.flatnonzero(black > 0.5).max() / width
    assert 0.6 < spine < 0.95
    for i in range(3):
        mask = _pixels(img, wheel_colour(i))
        cols = _columns(mask)
        assert mask.sum() > 2000, f"RW{i + 1}: {mask.sum()} pixels"
        inside, outside = cols[cols < spine], cols[cols > spine]
        # drawn across the time axis, and in the legends beside the axes
        assert inside.min() < 0.2 and np.ptp(inside) > 0.5
        assert len(outside), f"RW{i + 1} has no legend entry beside the axes"


def test_fault_modes_are_named_by_their_wheels_and_show_truth_and_methods(tmp_path: Path) -> None:
    names, index = fault_mode_labels(
        {
            "true": np.array([[0, 0, 0], [1, 0, 0], [0, 1, 1], [1, 1, 1]]),
            "MEMMAE": np.array([[0, 0, 0], [0, 1, 0], [0, 1, 1], [0, 0, 1]]),
        }
    )
    assert names == ["none", "RW1", "RW2", "RW3", "RW2+RW3", "RW1+RW2+RW3"]
    assert index["true"].tolist() == [0, 1, 4, 5] and index["MEMMAE"].tolist() == [0, 2, 4, 3]
    assert main(["reproduce", "comparison", "--out", str(tmp_path)]) == 0
    img = mimage.imread(tmp_path / "comparison" / "fault_modes.png")
    top, bottom = img[: img.shape[0] // 2], img[img.shape[0] // 2 :]
    for half, method_colour in ((top, "C3"), (bottom, "C4")):
        assert _pixels(half, "0.6").sum() > 1000  # the truth, thick grey
        assert _pixels(half, method_colour).sum() > 300  # the method's flags
    assert _pixels(img, "C0").sum() < 50  # no stray default colour
    speeds = mimage.imread(tmp_path / "comparison" / "wheel_speeds.png")
    for i in range(3):
        assert _pixels(speeds, wheel_colour(i)).sum() > 500


def test_every_panel_of_the_campaign_summary_has_content(tmp_path: Path) -> None:
    argv = ["campaign", "--runs", "12", "--seed", "3", "--workers", "1", "--out", str(tmp_path)]
    assert main(argv) == 0
    img = mimage.imread(tmp_path / "summary.png")
    width = img.shape[1]
    panels = [img[:, k * width // 5 : (k + 1) * width // 5] for k in range(5)]
    for k, panel in enumerate(panels[:3]):  # bars and histograms: one colour per method
        for colour in ("C0", "C1"):
            rgb = np.array(mcolors.to_rgb(colour))
            if k == 2:  # the histograms are drawn at alpha 0.6 over white
                rgb = 0.6 * rgb + 0.4
            assert _pixels(panel, mcolors.to_hex(rgb)).sum() > 300, (k, colour)
    # the confusion matrix (Blues) and the ROC curve
    blues = (panels[3][..., 2] > panels[3][..., 0] + 0.2).sum()
    assert blues > 2000
    assert _pixels(panels[4], "C0").sum() > 100


def test_cause_probability_curves_differ_by_style() -> None:
    assert len(set(CAUSE_STYLES.values())) == len(CAUSE_STYLES) == len(memmae.estimators.CAUSES)
