"""Monte Carlo campaigns: random fault scenarios, detection statistics.

Each run ``i`` of a campaign with seed ``S`` is generated from its own
generator ``numpy.random.default_rng([S, i])``, so a run's scenario, its
simulation seed and its results depend only on ``(S, i)``: not on the number
of workers, the chunking, the scheduler or an interruption. Runs are computed
in chunks; each finished chunk is written to ``DIR/parts/`` at once, so an
interrupted campaign keeps what it finished and ``resume=True`` computes only
the missing chunks. ``DIR/runs.parquet`` is the concatenation ordered by run
index and method.

Execution is local by default (a process pool on all cores, at most two
chunks per worker in flight) or on a Dask ``distributed`` cluster
(``scheduler="tcp://host:port"`` or a ``Client``), where every chunk is a
task with retries; a lost worker's chunks are recomputed elsewhere, and a
chunk is written once, keyed by its first run index.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import SpacecraftConfig
from .errors import InputError
from .estimators import make_estimator
from .metrics import CLEAR_GRACE_S, declared_flags, detection_metrics, last_decision
from .scenarios import FaultSpec, Maneuver, Scenario
from .simulation import simulate

__all__ = ["ROC_FALSE_ALARMS", "RunSpec", "generate", "run", "summarize"]

DURATION = 120.0
CHUNK = 10
#: False-alarm settings of MEMMAE's test swept for the ROC curve.
ROC_FALSE_ALARMS = (0.3, 0.1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10)
CAUSE_OF_KIND = {"dead": "K", "gain": "K", "viscous": "b", "coulomb": "c", "bias": "bias"}
METHODS = ("memmae", "emmae")


@dataclass(frozen=True)
class RunSpec:
    """One randomized scenario and the estimator's mismatched model."""

    index: int
    sim_seed: int
    preset: str
    scenario: Scenario
    inertia_scale: tuple[float, float, float]
    friction_scale: tuple[float, ...]
    gyro_bias: tuple[float, float, float]

    def plant(self) -> SpacecraftConfig:
        """The simulated spacecraft (the preset itself)."""
        return SpacecraftConfig.preset(self.preset)

    def model(self) -> SpacecraftConfig:
        """The configuration handed to the estimator: inertia, friction and
        gyro bias off from the plant's."""
        cfg = self.plant()
        j = np.array(cfg.inertia) * np.diag(self.inertia_scale)
        wheels = tuple(
            dataclasses.replace(
                w, viscous=w.viscous * s, coulomb=w.coulomb * s, stribeck=w.stribeck * s
            )
            for w, s in zip(cfg.wheels, self.friction_scale)
        )
        sensors = dataclasses.replace(cfg.sensors, gyro_bias=self.gyro_bias)
        return cfg.with_changes(inertia=tuple(map(tuple, j)), wheels=wheels, sensors=sensors)


def generate(campaign_seed: int, index: int) -> RunSpec:
    """The scenario of run ``index`` (deterministic in ``(campaign_seed, index)``)."""
    rng = np.random.default_rng([campaign_seed, index])
    preset = "reference" if rng.random() < 0.6 else "pyramid4"
    n = 3 if preset == "reference" else 4
    kind = rng.choice(["slew", "pointing", "sinusoidal"], p=[0.2, 0.2, 0.6])
    if kind == "sinusoidal":
        maneuver = Maneuver(
            amplitude_deg=tuple(float(v) for v in rng.uniform(5, 30, 3)),
            period=tuple(float(v) for v in rng.uniform(20, 80, 3)),
        )
    else:
        lim = (90.0, 60.0, 180.0) if kind == "slew" else (45.0, 45.0, 90.0)
        maneuver = Maneuver.target(*(float(rng.uniform(-m, m)) for m in lim))
    n_faults = int(rng.choice([0, 1, 2], p=[0.25, 0.5, 0.25]))
    wheels = rng.choice(np.arange(1, n + 1), size=n_faults, replace=False)
    nominal = SpacecraftConfig.preset(preset).wheels[0]
    faults: list[FaultSpec] = []
    for w in sorted(int(x) for x in wheels):
        fk = str(rng.choice(["dead", "gain", "viscous", "coulomb", "bias"]))
        magnitude = {
            "dead": 0.0,
            "gain": float(rng.uniform(0.0, 0.7)),
            "viscous": nominal.viscous * float(rng.uniform(10, 200)),
            "coulomb": nominal.coulomb * float(rng.uniform(3, 20)),
            "bias": float(rng.uniform(0.005, 0.05) * rng.choice([-1.0, 1.0])),
        }[fk]
        onset = round(float(rng.uniform(10, DURATION - 40)), 1)
        length = round(float(rng.uniform(10, 30)), 1)
        end = min(onset + length, DURATION - 5)
        faults.append(FaultSpec(w, fk, onset, end, magnitude))
        if rng.random() < 0.2 and end + 12 < DURATION - 5:  # intermittent: once more
            again = round(end + float(rng.uniform(5, 10)), 1)
            faults.append(FaultSpec(w, fk, again, min(again + length, DURATION - 2), magnitude))
    return RunSpec(
        index=index,
        sim_seed=int(rng.integers(0, 2**31)),
        preset=preset,
        scenario=Scenario(f"run{index}", maneuver, tuple(faults), DURATION),
        inertia_scale=tuple(float(v) for v in rng.uniform(0.9, 1.1, 3)),
        friction_scale=tuple(float(v) for v in rng.uniform(0.7, 1.3, n)),
        gyro_bias=tuple(float(v) for v in rng.uniform(-2e-5, 2e-5, 3)),
    )


def evaluate(spec: RunSpec, methods: Sequence[str]) -> list[dict[str, Any]]:
    """Simulates one run and scores each method on it (one row per method)."""
    t0 = time.process_time()
    run_ = simulate(spec.scenario, spec.plant(), seed=spec.sim_seed)
    sim_cpu = time.process_time() - t0
    model = spec.model()
    n = run_.wheel_count
    args = (run_.t, run_.gyro, run_.wheel_speed, run_.cmd)
    rows = []
    faults = spec.scenario.faults
    for method in methods:
        t1 = time.process_time()
        r = make_estimator(model, method).run(*args)
        flagged = r["flagged"] if method == "memmae" else declared_flags(r["flagged_wheel"], n)
        m = detection_metrics(run_.t, flagged, run_.faulty, faults)
        cpu = time.process_time() - t1
        per_fault = []
        for f in faults:
            hit = np.flatnonzero(
                (run_.t >= f.onset - 1e-9) & (run_.t < f.end) & flagged[:, f.wheel - 1]
            )
            decided = None
            if method == "memmae":
                found = last_decision(r["events"], f.wheel, f.onset, f.end + CLEAR_GRACE_S)
                decided = None if found is None else found[0][3]
            per_fault.append(
                {
                    "wheel": f.wheel,
                    "kind": f.kind,
                    "magnitude": f.magnitude,
                    "onset": f.onset,
                    "end": f.end,
                    "delay": float(run_.t[hit[0]] - f.onset) if len(hit) else None,
                    "cause_true": CAUSE_OF_KIND[f.kind],
                    "cause_decided": decided,
                }
            )
        roc = []
        if method == "memmae":
            for alpha in ROC_FALSE_ALARMS:
                # the clearing level must stay above the flagging level
                clear = max(0.05, min(0.9, 2 * alpha))
                est = make_estimator(model, "memmae", false_alarm=alpha, clear_level=clear)
                ra = est.run(*args)
                ma = detection_metrics(run_.t, ra["flagged"], run_.faulty, faults)
                roc.append(
                    {
                        "false_alarm": alpha,
                        "detected": sum(
                            1
                            for e in ma["events"]
                            for v in e["flagged_at"].values()
                            if v is not None
                        ),
                        "false_alarms": ma["false_alarms"],
                    }
                )
        rows.append(
            {
                "run": spec.index,
                "method": method,
                "sim_seed": spec.sim_seed,
                "preset": spec.preset,
                "wheels": n,
                "maneuver": spec.scenario.maneuver.kind,
                "n_faults": len({f.wheel for f in faults}),
                "fault_kinds": ",".join(sorted({f.kind for f in faults})),
                "intermittent": len(faults) > len({f.wheel for f in faults}),
                "inertia_scale": json.dumps(spec.inertia_scale),
                "friction_scale": json.dumps(spec.friction_scale),
                "gyro_bias": json.dumps(spec.gyro_bias),
                "faults": json.dumps(per_fault),
                "roc": json.dumps(roc),
                "max_delay": m["max_delay"],
                "missed": m["missed"],
                "false_alarms": m["false_alarms"],
                "healthy_hours": m["healthy_hours"],
                "isolation_accuracy": m["isolation_accuracy"],
                "ekf_steps": int(np.asarray(r["ekf_steps"]).sum()),
                "cpu_s": cpu + sim_cpu,
            }
        )
    return rows


def run_chunk(seed: int, start: int, stop: int, methods: tuple[str, ...]) -> list[dict[str, Any]]:
    """Runs ``start .. stop - 1`` (a worker's task)."""
    rows: list[dict[str, Any]] = []
    for i in range(start, stop):
        rows.extend(evaluate(generate(seed, i), methods))
    return rows


def _chunks(runs: int, size: int) -> list[tuple[int, int]]:
    return [(s, min(s + size, runs)) for s in range(0, runs, size)]


def _part_path(out: Path, start: int) -> Path:
    return out / "parts" / f"chunk-{start:09d}.parquet"


def _write_part(out: Path, start: int, rows: list[dict[str, Any]]) -> None:
    import pandas as pd

    path = _part_path(out, start)
    tmp = path.with_suffix(".tmp")
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    os.replace(tmp, path)  # a part is either complete or absent


def _local(
    todo: list[tuple[int, int]], seed: int, methods: tuple[str, ...], workers: int
) -> Iterator[tuple[int, list]]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        pending: dict[Any, int] = {}
        queue = list(todo)
        try:
            while queue or pending:
                while queue and len(pending) < 2 * workers:
                    start, stop = queue.pop(0)
                    pending[pool.submit(run_chunk, seed, start, stop, methods)] = start
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    start = pending.pop(fut)
                    yield start, fut.result()
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


def _dask(
    todo: list[tuple[int, int]], seed: int, methods: tuple[str, ...], scheduler: Any
) -> Iterator[tuple[int, list]]:
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        window = max(2 * sum(client.nthreads().values()), 2)
        queue = list(todo)

        def submit(start: int, stop: int) -> Any:
            return client.submit(
                run_chunk,
                seed,
                start,
                stop,
                methods,
                key=f"memmae-campaign-{seed}-{start}-{stop}",
                retries=5,
                pure=False,
            )

        ac = as_completed()
        while queue and ac.count() < window:
            ac.add(submit(*queue.pop(0)))
        for fut in ac:
            start = int(fut.key.split("-")[-2])
            rows = fut.result()
            fut.release()
            yield start, rows
            if queue:
                ac.add(submit(*queue.pop(0)))
    finally:
        if not isinstance(scheduler, Client):
            client.close()


def run(
    runs: int,
    seed: int = 0,
    methods: Sequence[str] = METHODS,
    workers: int | None = None,
    scheduler: Any = None,
    out: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    on_chunk: Callable[[int], None] | None = None,
    chunk: int = CHUNK,
) -> Any:
    """Runs a campaign; returns the ``runs`` table as a pandas DataFrame.

    With ``out``, each finished chunk is written under ``out/parts`` and the
    table to ``out/runs.parquet``; ``resume`` reuses finished chunks.
    ``on_chunk(start)`` is called after each chunk is stored (tests use it to
    interrupt or kill workers).
    """
    import pandas as pd

    if runs < 1:
        raise InputError(f"runs: must be at least 1, got {runs}")
    methods = tuple(methods)
    for m in methods:
        if m not in METHODS:
            raise InputError(f"methods: unknown method {m!r} (expected memmae or emmae)")
    workers = workers or os.cpu_count() or 1
    if chunk < 1:
        raise InputError(f"chunk: must be at least 1, got {chunk}")
    chunks = _chunks(runs, chunk)
    results: dict[int, list[dict[str, Any]]] = {}
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        (out_dir / "parts").mkdir(parents=True, exist_ok=True)
        if resume:
            for start, _ in chunks:
                if _part_path(out_dir, start).exists():
                    results[start] = pd.read_parquet(_part_path(out_dir, start)).to_dict("records")
        else:
            for p in (out_dir / "parts").glob("chunk-*.parquet"):
                p.unlink()
    todo = [c for c in chunks if c[0] not in results]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=runs,
            initial=sum(b - a for a, b in chunks if a in results),
            unit="run",
            disable=None,
        )
    source = (
        _dask(todo, seed, methods, scheduler)
        if scheduler is not None
        else _local(todo, seed, methods, workers)
    )
    sizes = dict(chunks)
    for start, rows in source:
        if start in results:  # a retried task finishing twice: keep the first
            continue
        results[start] = rows
        if out_dir is not None:
            _write_part(out_dir, start, rows)
        if bar is not None:
            bar.update(sizes[start] - start)
        if on_chunk is not None:
            on_chunk(start)
    if bar is not None:
        bar.close()
    frame = pd.DataFrame([r for start in sorted(results) for r in results[start]])
    frame = frame.sort_values(["run", "method"], kind="stable").reset_index(drop=True)
    if out_dir is not None:
        frame.to_parquet(out_dir / "runs.parquet", index=False)
    return frame


# -- summary -----------------------------------------------------------------


def _percentile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarize(frame: Any) -> dict[str, Any]:
    """Per method and fault kind: detection rate, median and 95th-percentile
    delay, false alarms per hour, isolation accuracy, cause accuracy."""
    summary: dict[str, Any] = {"runs": int(frame["run"].nunique()), "methods": {}}
    for method, g in frame.groupby("method", sort=True):
        faults = [f for s in g["faults"] for f in json.loads(s)]
        hours = float(g["healthy_hours"].sum())
        per_kind: dict[str, Any] = {}
        for kind in sorted({f["kind"] for f in faults}) + ["all"]:
            fs = [f for f in faults if kind in ("all", f["kind"])]
            delays = [f["delay"] for f in fs if f["delay"] is not None]
            detected = [f for f in fs if f["delay"] is not None]
            entry = {
                "faults": len(fs),
                "detection_rate": len(detected) / len(fs) if fs else None,
                "median_delay": _percentile(delays, 50),
                "p95_delay": _percentile(delays, 95),
            }
            if method == "memmae":
                correct = [f for f in detected if f["cause_decided"] == f["cause_true"]]
                entry["cause_accuracy"] = len(correct) / len(detected) if detected else None
                entry["cause_ambiguous"] = (
                    sum(1 for f in detected if f["cause_decided"] and "|" in f["cause_decided"])
                    / len(detected)
                    if detected
                    else None
                )
            per_kind[kind] = entry
        iso = g["isolation_accuracy"].dropna()
        summary["methods"][method] = {
            "false_alarms": int(g["false_alarms"].sum()),
            "healthy_hours": hours,
            "false_alarms_per_hour": float(g["false_alarms"].sum()) / hours if hours > 0 else None,
            "isolation_accuracy": float(iso.mean()) if len(iso) else None,
            "cpu_s_per_run": float(g["cpu_s"].mean()),
            "ekf_steps_per_run": float(g["ekf_steps"].mean()),
            "by_kind": per_kind,
        }
        if method == "memmae":
            roc: dict[float, dict[str, float]] = {}
            total_faults = len(faults)
            for s in g["roc"]:
                for p in json.loads(s):
                    e = roc.setdefault(p["false_alarm"], {"detected": 0, "false_alarms": 0})
                    e["detected"] += p["detected"]
                    e["false_alarms"] += p["false_alarms"]
            summary["methods"][method]["roc"] = [
                {
                    "false_alarm": a,
                    "detection_rate": v["detected"] / total_faults if total_faults else None,
                    "false_alarms_per_hour": v["false_alarms"] / hours if hours > 0 else None,
                }
                for a, v in sorted(roc.items(), reverse=True)
            ]
    return summary


def plot_summary(frame: Any, summary: dict[str, Any], path: Path) -> Path:
    """Delay distributions, cause confusion matrix (MEMMAE), ROC curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(1, 3, figsize=(15, 4.5))
    for method, g in frame.groupby("method", sort=True):
        delays = [f["delay"] for s in g["faults"] for f in json.loads(s) if f["delay"] is not None]
        if delays:
            a.hist(delays, bins=30, alpha=0.6, label=method.upper())
    a.set_xlabel("detection delay (s)")
    a.set_ylabel("faults")
    a.set_title("Detection delay")
    a.legend()
    causes = ["K", "b", "c", "bias"]
    cols = causes + ["ambiguous", "undecided", "missed"]
    mat = np.zeros((len(causes), len(cols)))
    for s in frame[frame.method == "memmae"]["faults"]:
        for f in json.loads(s):
            r = causes.index(f["cause_true"])
            if f["delay"] is None:
                k = cols.index("missed")
            elif f["cause_decided"] is None:
                k = cols.index("undecided")
            elif "|" in f["cause_decided"]:
                k = cols.index("ambiguous")
            else:
                k = cols.index(f["cause_decided"])
            mat[r, k] += 1
    b.imshow(mat, cmap="Blues")
    b.set_xticks(range(len(cols)), cols, rotation=30)
    b.set_yticks(range(len(causes)), causes)
    for (i, j), v in np.ndenumerate(mat):
        b.text(j, i, f"{int(v)}", ha="center", va="center")
    b.set_xlabel("decided cause")
    b.set_ylabel("true cause")
    b.set_title("MEMMAE cause confusion")
    roc = summary["methods"].get("memmae", {}).get("roc", [])
    if roc:
        c.plot([p["false_alarms_per_hour"] for p in roc], [p["detection_rate"] for p in roc], "o-")
        for p in roc:
            c.annotate(f"{p['false_alarm']:g}", (p["false_alarms_per_hour"], p["detection_rate"]))
    c.set_xlabel("false alarms per hour of healthy wheel")
    c.set_ylabel("detection rate")
    c.set_title("MEMMAE ROC over the false-alarm setting")
    c.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_outputs(frame: Any, out: Path) -> dict[str, Any]:
    """``summary.json`` and ``summary.png`` beside ``runs.parquet``."""
    summary = summarize(frame)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    plot_summary(frame, summary, out / "summary.png")
    return summary
