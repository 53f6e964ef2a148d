"""Mutation fuzzing of the telemetry and configuration readers.

Each input is a valid telemetry CSV (or Parquet) and spacecraft TOML with
one to three random mutations (odd cells, dropped, duplicated or renamed
columns, swapped or repeated rows, truncation, unit changes, bad TOML
values). Every input must give either a diagnosis whose outputs are sound
or a one-line memmae error; anything else (another exception, a panic, a
NaN statistic, a result that does not match its input) is a failure.
Deterministic: input ``k`` of seed ``s`` depends only on ``(s, k)``.

``pytest tests/test_fuzz.py`` runs a few hundred inputs (part of
``make test``); ``python tests/test_fuzz.py 10000`` (``make fuzz``) the
dedicated run.
"""

from __future__ import annotations

import io
import re
import sys
import tempfile
from collections import Counter
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import memmae
import numpy as np
from memmae.cli import main
from memmae.diagnosis import diagnose
from memmae.errors import MemmaeError
from memmae.telemetry import read_telemetry

CELLS = [
    "",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e309",
    "abc",
    "0x10",
    "True",
    " 3 ",
    "1e-320",
    "--",
    "\u0661\u0662",
    '"q"',
    "1;5",
    "+",
    ".",
    "1e",
    "9" * 400,
    "-0",
    "null",
]
TOML_VALUES = [
    "-1",
    "0",
    "1e400",
    "nan",
    "inf",
    '"x"',
    "true",
    "[1, 2]",
    "1e20",
    "2.5",
    "-0.0",
    "1e-300",
    "{a = 1}",
    "[[1,2,3],[1,2,3]]",
    "5000000000",
]


def _base(tmp: Path) -> tuple[str, str]:
    run = memmae.simulate(
        memmae.get_scenario("detection"), memmae.SpacecraftConfig.reference(), seed=1, duration=20
    )
    buf = io.StringIO()
    run.telemetry_frame().iloc[140:200].to_csv(buf, index=False)
    return buf.getvalue(), run.spacecraft.to_toml()


def _mutate_csv(text: str, rng: np.random.Generator) -> str:
    try:
        return _mutate_csv_once(text, rng)
    except (IndexError, ValueError):  # a mutation that does not fit an earlier one
        return text


def _mutate_csv_once(text: str, rng: np.random.Generator) -> str:
    lines = text.splitlines() or [""]
    header, rows = lines[0].split(","), [r.split(",") for r in lines[1:]]
    op = int(rng.integers(0, 12))
    if op == 0 and rows:  # an odd cell
        r, c = int(rng.integers(0, len(rows))), int(rng.integers(0, len(header)))
        rows[r][c] = str(rng.choice(CELLS))
    elif op == 1:  # a column dropped
        c = int(rng.integers(0, len(header)))
        header.pop(c)
        for r in rows:
            r.pop(c)
    elif op == 2:  # a column renamed to another's name
        a, b = rng.choice(len(header), 2, replace=False)
        header[a] = header[b]
    elif op == 3 and len(rows) > 2:  # two rows swapped
        a, b = rng.choice(len(rows), 2, replace=False)
        rows[a], rows[b] = rows[b], rows[a]
    elif op == 4 and rows:  # a row repeated
        r = int(rng.integers(0, len(rows)))
        rows.insert(r, list(rows[r]))
    elif op == 5:  # truncated anywhere
        body = "\n".join([",".join(header)] + [",".join(r) for r in rows])
        return body[: int(rng.integers(0, len(body) + 1))]
    elif op == 6:  # time in milliseconds
        for r in rows:
            try:
                r[0] = repr(float(r[0]) * 1000.0)
            except ValueError:
                pass
    elif op == 7 and rows:  # a row with one cell too many or too few
        r = int(rng.integers(0, len(rows)))
        rows[r] = rows[r] + ["1"] if rng.random() < 0.5 else rows[r][:-1]
    elif op == 8 and rows:  # a whole column replaced
        c = int(rng.integers(0, len(header)))
        v = str(rng.choice(CELLS))
        for r in rows:
            r[c] = v
    elif op == 9 and rows:  # rows removed (a gap) or all rows removed
        k = int(rng.integers(0, len(rows)))
        del rows[k : k + int(rng.integers(1, 30))]
    elif op == 10:  # a stuck or wild stretch
        c = int(rng.integers(1, len(header)))
        k = int(rng.integers(0, max(len(rows) - 1, 1)))
        for r in rows[k : k + int(rng.integers(1, 20))]:
            r[c] = rows[k][c] if rng.random() < 0.5 else repr(float(10.0 ** rng.uniform(-3, 300)))
    else:  # raw bytes garbage appended
        return text + "".join(chr(int(x)) for x in rng.integers(0, 0x2FF, 20))
    return "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"


def _mutate_toml(text: str, rng: np.random.Generator) -> str:
    lines = text.splitlines()
    numeric = [i for i, x in enumerate(lines) if re.match(r"^\w+ = [-\d\[]", x)]
    op = int(rng.integers(0, 5))
    if op == 0 and numeric:
        i = int(rng.choice(numeric))
        key = lines[i].split(" = ")[0]
        lines[i] = f"{key} = {rng.choice(TOML_VALUES)}"
    elif op == 1 and lines:
        del lines[int(rng.integers(0, len(lines)))]
    elif op == 2 and lines:
        i = int(rng.integers(0, len(lines)))
        lines.insert(i, lines[i])
    elif op == 3:
        lines.append(f"unknown_{int(rng.integers(0, 9))} = 1")
    else:
        return text[: int(rng.integers(0, len(text) + 1))]
    return "\n".join(lines) + "\n"


def _sound(d: memmae.Diagnosis, rows: int) -> str | None:
    """What is wrong with an accepted result, or None."""
    st = d.status
    if len(st) != rows or len(d.telemetry) != rows:
        return f"{len(st)} status rows for {rows} telemetry rows"
    for key in ("statistic", "threshold"):
        v = st.filter(like=f"_{key}").to_numpy()
        if not np.isfinite(v).all():
            return f"non-finite {key}"
    if not (np.diff(d.telemetry.t) > 0).all():
        return "time not increasing"
    t0, t1 = d.telemetry.t[0], d.telemetry.t[-1]
    if any(not (t0 <= e[0] <= t1) for e in d.events):
        return "event outside the telemetry"
    return None


def _one_line(e: BaseException) -> bool:
    msg = str(e)
    return bool(msg) and "\n" not in msg and "Traceback" not in msg


def fuzz(n: int, seed: int = 0, cli_every: int = 25) -> Counter:
    """Runs ``n`` inputs; returns the outcome counts; raises on a failure."""
    outcomes: Counter = Counter()
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        csv_text, toml_text = _base(tmp)
        for k in range(n):
            rng = np.random.default_rng([seed, k])
            text, toml = csv_text, toml_text
            for _ in range(int(rng.integers(1, 4))):
                if rng.random() < 0.85:
                    text = _mutate_csv(text, rng)
                else:
                    toml = _mutate_toml(toml, rng)
            tel_path = tmp / f"in{k % 2}.csv"
            tel_path.write_text(text, encoding="utf-8", errors="surrogateescape")
            if rng.random() < 0.15:  # the same content as Parquet, when it parses
                try:
                    import pandas as pd

                    frame = pd.read_csv(tel_path)
                    tel_path = tmp / "in.parquet"
                    frame.to_parquet(tel_path)
                except Exception:  # noqa: BLE001 - pandas cannot even read it: keep the CSV
                    pass
            cfg_path = tmp / "sc.toml"
            cfg_path.write_text(toml)
            where = f"input {k} (seed {seed})"
            try:
                cfg = memmae.SpacecraftConfig.load(cfg_path)
                tel = read_telemetry(tel_path, cfg.wheel_count, cfg.sensors.dt)
                d = diagnose(tel, cfg)
            except MemmaeError as e:
                if not _one_line(e):
                    raise AssertionError(f"{where}: not a one-line error: {e!r}") from e
                outcomes[type(e).__name__] += 1
            else:
                problem = _sound(d, len(tel))
                if problem:
                    raise AssertionError(f"{where}: unsound result: {problem}")
                outcomes["result"] += 1
            if k % cli_every == 0:
                out, err = io.StringIO(), io.StringIO()
                with redirect_stdout(out), redirect_stderr(err):
                    rc = main(
                        [
                            "diagnose",
                            str(tel_path),
                            "--config",
                            str(cfg_path),
                            "--out",
                            str(tmp / "o"),
                        ]
                    )
                lines = err.getvalue().strip().splitlines()
                if rc not in (0, 2) or (rc == 2 and len(lines) != 1) or (rc == 0 and lines):
                    raise AssertionError(f"{where}: CLI exit {rc}, stderr {err.getvalue()!r}")
                outcomes[f"cli_{rc}"] += 1
    return outcomes


def test_fuzz_readers_a_few_hundred_inputs() -> None:
    outcomes = fuzz(300, seed=0)
    # both kinds of outcome occur: the fuzzer is neither too kind nor too cruel
    assert outcomes["result"] >= 50 and sum(outcomes.values()) - outcomes["result"] >= 50, outcomes


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    counts = fuzz(n, seed)
    print(f"{n} inputs (seed {seed}): " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
