"""The documentation against the code: the example outputs it quotes are
what the commands print, its example files run, and nothing the package
ships points to documents it does not ship."""

from __future__ import annotations

import re
from pathlib import Path

import memmae
import pytest
from memmae import Scenario
from memmae.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_the_quoted_diagnosis_lines_are_what_diagnose_prints(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sim = tmp_path / "detection"
    assert main(["simulate", "--scenario", "detection", "--seed", "1", "--out", str(sim)]) == 0
    capsys.readouterr()
    argv = ["diagnose", str(sim / "telemetry.csv"), "--config", str(sim / "spacecraft.toml")]
    assert main([*argv, "--out", str(tmp_path / "diag")]) == 0
    printed = capsys.readouterr().out.splitlines()
    quickstart = (ROOT / "docs" / "quickstart.md").read_text()
    block = quickstart.split("```text\n", 1)[1].split("```", 1)[0].splitlines()
    assert block and block == printed[: len(block)]
    readme = " ".join((ROOT / "README.md").read_text().split())
    quoted = re.search(r"prints one line per event, [^(]*\(`([^`]+)`\)", readme)
    assert quoted is not None and quoted.group(1) in printed


def test_the_example_scenario_file_flies() -> None:
    s = Scenario.load(ROOT / "docs" / "examples" / "rehearsal.toml")
    assert s.spacecraft == "pyramid4" and len(s.maneuvers) == 2 and len(s.faults) == 2
    run = memmae.simulate(s, seed=0, duration=5.0)
    assert run.wheel_count == 4 and len(run.t) == 51


def test_the_package_points_to_no_document_it_does_not_ship() -> None:
    package = ROOT / "python" / "memmae"
    for path in sorted(package.rglob("*.py*")):
        if path.suffix not in (".py", ".pyi"):
            continue
        text = path.read_text()
        for pattern in (r"\bSPEC\b", r"shared/", r"docs/[\w/]+\.md", r"DESIGN\.md"):
            assert not re.search(pattern, text), f"{path.relative_to(ROOT)}: {pattern}"
