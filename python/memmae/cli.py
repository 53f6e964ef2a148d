"""The ``memmae`` command line.

User errors (bad arguments, unknown names, malformed files) print one line,
``memmae: error: ...``, and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import MemmaeError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(message)


class _UsageError(Exception):
    pass


class _Formatter(argparse.HelpFormatter):
    """Shows each option's default (``(default: 0)``) where it has one."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "default" not in text
            and action.default is not None
            and action.default is not False
            and action.default != argparse.SUPPRESS
            and not action.required
            and action.option_strings
        ):
            text += " (default: %(default)s)"
        return text


def _spacecraft(arg: str, option: str = "--spacecraft"):
    from .config import PRESETS, SpacecraftConfig

    if arg in PRESETS or arg.endswith(".toml") or Path(arg).exists():
        return SpacecraftConfig.resolve(arg)
    raise MemmaeError(f"{option}: expected {', '.join(PRESETS)} or a .toml file, got {arg!r}")


def _input_path(arg: str) -> Path | None:
    """``arg`` as a path when it names a file (a preset name does not)."""
    p = Path(arg)
    return p if p.exists() else None


def _non_negative_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {s!r}")
    return v


def _positive_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {s!r}") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {s!r}")
    return v


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .scenarios import SCENARIOS, Scenario, get_scenario
    from .simulation import simulate

    given = args.scenario
    if given not in SCENARIOS and (given.endswith(".toml") or Path(given).exists()):
        scenario = Scenario.load(given)
        inputs = [Path(given)]
    else:
        scenario = get_scenario(given)
        inputs = []
    choice = args.spacecraft or scenario.spacecraft or "reference"
    if args.engine == "basilisk":
        return _simulate_basilisk(args, scenario, choice, tuple(inputs))
    sc = _spacecraft(choice)
    inputs.append(_input_path(choice))
    run = simulate(scenario, sc, seed=args.seed, duration=args.duration, fdir=args.fdir == "on")
    paths = run.write(args.out, inputs=tuple(inputs))
    for t, wheel, action in run.reconfigurations():
        print(f"FDIR at {t:.1f} s: RW{wheel} {action}")
    print(
        f"simulated {scenario.name} ({len(run.t)} samples, {run.t[-1]:.1f} s, "
        f"{sc.wheel_count} wheels, seed {args.seed}) -> {', '.join(str(p) for p in paths)}"
    )
    return 0


def _simulate_basilisk(args: argparse.Namespace, scenario: Any, preset: str, inputs: tuple) -> int:
    from .config import PRESETS

    try:
        from . import basilisk
    except ImportError:
        raise MemmaeError(
            "--engine basilisk: Basilisk is not installed in this environment; "
            "run .venv-basilisk/bin/memmae (make basilisk creates it)"
        ) from None
    if preset not in PRESETS:
        raise MemmaeError(
            f"--engine basilisk: flies the presets {', '.join(PRESETS)}, got {preset!r}"
        )
    duration = scenario.duration if args.duration is None else args.duration
    flight = basilisk.build(
        preset,
        scenario.maneuvers,
        scenario.faults,
        duration,
        seed=args.seed,
        fdir=args.fdir == "on",
    ).run()
    paths = flight.write(args.out, inputs=inputs)
    print(
        f"simulated {scenario.name} in Basilisk ({len(flight.memmae.reports)} samples, "
        f"{duration:.1f} s, {flight.config.wheel_count} wheels, seed {args.seed}) -> "
        + ", ".join(str(p) for p in paths)
    )
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .reproduce import SCENARIO_NAMES, reproduce, write_report

    names = SCENARIO_NAMES if args.scenario == "all" else (args.scenario,)
    out: Path = args.out
    results = {}
    for name in tqdm(names, desc="reproduce", unit="scenario", disable=None):
        results[name] = reproduce(name, seed=args.seed, out=out)
    report = write_report(results, out)
    print(f"wrote {', '.join(str(out / n) for n in names)} and {report}")
    return 0


def _rate(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate per wheel-hour, got {s!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive rate per wheel-hour, got {s!r}")
    return v


def _cmd_diagnose(args: argparse.Namespace) -> int:
    from .diagnosis import diagnose_file
    from .estimators import has_option

    cfg = _spacecraft(args.config, "--config")
    options = {}
    if args.false_alarm_rate is not None:
        if not has_option(args.method, "false_alarm_rate"):
            raise MemmaeError(f"--false-alarm-rate: not an option of --method {args.method}")
        options["false_alarm_rate"] = args.false_alarm_rate
    result = diagnose_file(
        args.telemetry,
        cfg,
        args.out,
        args.method,
        columns=args.columns,
        inputs=(_input_path(args.config), args.columns),
        **options,
    )
    for line in result.summary():
        print(line)
    return 0


def _cmd_config_template(args: argparse.Namespace) -> int:
    from .config import template

    text = template(args.spacecraft)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    from .outputs import OutputSet

    out: Path = args.out
    with OutputSet(out.parent, (out.name,), ()) as files:
        files.path(out.name).write_text(text, encoding="utf-8")
        files.commit()
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .benchmark import run_benchmarks, write_json

    res = run_benchmarks(quick=args.quick)
    width = max(len(k) for k in res)
    missing = False
    for k, v in res.items():
        missing = missing or v is None
        text = "not measured" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
        print(f"{k:<{width}}  {text}")
    if missing:
        print(
            "not measured: the comparison packages are optional; "
            "pip install -r requirements-bench.lock (or pip install 'memmae[bench]')"
        )
    if args.json is not None:
        write_json(res, args.json)
    return 0


def _fmt(v: object, spec: str) -> str:
    """A figure for people: rounded, ``n/a`` where there is none."""
    if isinstance(v, (int, float)) and math.isfinite(v):
        return format(v, spec)
    return "n/a"


def _cmd_campaign(args: argparse.Namespace) -> int:
    from . import campaign

    methods = tuple(m.strip() for m in args.methods.split(",") if m.strip())
    if args.workers is not None and args.scheduler is not None:
        raise MemmaeError("--workers and --scheduler exclude each other")
    t0 = time.perf_counter()
    try:
        campaign.run(
            args.runs,
            seed=args.seed,
            methods=methods,
            workers=args.workers,
            scheduler=args.scheduler,
            out=args.out,
            resume=args.resume,
            progress=True,
            fdir=args.fdir == "on",
            collect=False,
        )
    except KeyboardInterrupt:
        parts = args.out / "parts"
        print(
            f"memmae: interrupted; finished chunks are in {parts}; rerun with --resume",
            file=sys.stderr,
        )
        return 130
    summary = campaign.write_outputs_from(args.out)
    wall = time.perf_counter() - t0
    for method, m in summary["methods"].items():
        a = m["by_kind"].get("all", {})
        text = (
            f"{method}: detection rate {_fmt(a.get('detection_rate'), '.3f')}, "
            f"median delay {_fmt(a.get('median_delay'), '.1f')} s, "
            f"p95 {_fmt(a.get('p95_delay'), '.1f')} s, "
            f"false alarms/h {_fmt(m['false_alarms_per_hour'], '.3g')}"
        )
        if "cause_accuracy" in a:
            text += f", cause accuracy {_fmt(a.get('cause_accuracy'), '.3f')}"
        print(text)
    if "fdir" in summary:
        f = summary["fdir"]
        print(
            f"FDIR: pointing error after {f['faults']} faults, RMS median "
            f"{f['rms_error_deg_with']['median']:.2f} deg with recovery, "
            f"{f['rms_error_deg_without']['median']:.2f} deg without; better with "
            f"{f['better_with_share']:.0%}, worse by > 10 % {f['worse_with_share']:.0%}"
        )
    print(f"{summary['runs']} runs in {wall:.1f} s -> {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    from . import __version__
    from .scenarios import SCENARIOS

    p = _Parser(prog="memmae", description="Reaction-wheel fault detection and diagnosis.")
    p.add_argument("--version", action="version", version=f"memmae {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="simulate a scenario and write telemetry, truth and config")
    s.add_argument(
        "--scenario",
        required=True,
        help=f"one of {', '.join(SCENARIOS)}, or your own FILE.toml (maneuvers and faults)",
    )
    s.add_argument(
        "--seed", type=_non_negative_int, default=0, help="seed of the noise and disturbances"
    )
    s.add_argument(
        "--duration", type=_positive_float, default=None, help="seconds (default: the scenario's)"
    )
    s.add_argument(
        "--spacecraft",
        default=None,
        help="reference, pyramid4 or FILE.toml (default: the scenario file's, else reference)",
    )
    s.add_argument(
        "--fdir",
        choices=["on", "off"],
        default="off",
        help="close the loop: MEMMAE in the loop reconfigures the wheels",
    )
    s.add_argument(
        "--engine",
        choices=["builtin", "basilisk"],
        default="builtin",
        help="the simulator: memmae's own, or Basilisk with memmae in the loop "
        "(needs Basilisk: .venv-basilisk/bin/memmae)",
    )
    s.add_argument("--out", required=True, type=Path, help="output folder")
    s.set_defaults(func=_cmd_simulate)

    r = sub.add_parser(
        "reproduce",
        help="reproduce the paper's scenarios (and fdir, recovery after isolation): "
        "metrics, figures, report",
    )
    r.add_argument(
        "scenario", choices=["slew", "detection", "diagnosis", "comparison", "fdir", "all"]
    )
    r.add_argument("--seed", type=_non_negative_int, default=0, help="simulation seed")
    r.add_argument("--out", required=True, type=Path, help="output folder")
    r.set_defaults(func=_cmd_reproduce)

    d = sub.add_parser("diagnose", help="diagnose recorded telemetry (CSV or Parquet)")
    d.add_argument(
        "telemetry",
        type=Path,
        help="telemetry .csv or .parquet (columns t, wx..wz, rwI_speed, rwI_cmd; SI units)",
    )
    d.add_argument(
        "--config",
        "--spacecraft",
        dest="config",
        required=True,
        help="the spacecraft that flew it: reference, pyramid4 or FILE.toml",
    )
    d.add_argument(
        "--columns",
        type=Path,
        default=None,
        help="column and unit mapping TOML for telemetry in other names or units "
        "(rpm, deg/s, mN m, ms, ISO timestamps)",
    )
    d.add_argument(
        "--method",
        choices=["memmae", "emmae", "emmae-full"],
        default="memmae",
        help="estimator: MEMMAE, EMMAE (dead-wheel bank) or EMMAE with every cause",
    )
    d.add_argument(
        "--false-alarm-rate",
        type=_rate,
        default=None,
        help="step-1 false alarms per wheel-hour the threshold is set for (default 1e-4)",
    )
    d.add_argument("--out", required=True, type=Path, help="output folder")
    d.set_defaults(func=_cmd_diagnose)

    b = sub.add_parser(
        "bench", help="time the estimators from Python and the same bank in NumPy/FilterPy/numba"
    )
    b.add_argument("--quick", action="store_true", help="fewer repetitions")
    b.add_argument("--json", type=Path, default=None, help="write the results to this JSON file")
    b.set_defaults(func=_cmd_bench)

    g = sub.add_parser("config", help="spacecraft configuration files")
    gsub = g.add_subparsers(dest="action", required=True, parser_class=_Parser)
    t = gsub.add_parser(
        "template",
        help="write a commented spacecraft TOML to edit",
        description="Write a commented spacecraft TOML (every key, its unit and default) "
        "to edit for your own spacecraft.",
    )
    t.add_argument(
        "--spacecraft", default="reference", help="preset to start from: reference, pyramid4"
    )
    t.add_argument("--out", type=Path, default=None, help="file to write (default: stdout)")
    t.set_defaults(func=_cmd_config_template)

    c = sub.add_parser("campaign", help="Monte Carlo campaign over random fault scenarios")
    c.add_argument("--runs", type=_non_negative_int, required=True, help="random scenarios to fly")
    c.add_argument(
        "--seed", type=_non_negative_int, default=0, help="campaign seed (scenarios and noise)"
    )
    c.add_argument("--methods", default="memmae,emmae", help="comma-separated: memmae, emmae")
    c.add_argument(
        "--workers",
        type=_non_negative_int,
        default=None,
        help="local processes (default: all cores)",
    )
    c.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    c.add_argument("--resume", action="store_true", help="reuse the chunks already in --out")
    c.add_argument(
        "--fdir",
        choices=["on", "off"],
        default="off",
        help="also fly every faulty run with FDIR in the loop and report the pointing error "
        "after each fault with and without recovery",
    )
    c.add_argument("--out", required=True, type=Path, help="output folder")
    c.set_defaults(func=_cmd_campaign)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args))
    except _UsageError as e:
        print(f"memmae: error: {e}", file=sys.stderr)
        return 2
    except MemmaeError as e:
        print(f"memmae: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (`| head`); every output file is written
        # already. Quiet, like a command killed by SIGPIPE.
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        print(f"memmae: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("memmae: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
