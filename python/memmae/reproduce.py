"""Reproduce the paper's scenarios (the scenario docs): metrics, figures and a report.

``memmae reproduce {slew,detection,diagnosis,comparison,all} --out DIR``
writes ``DIR/<scenario>/metrics.json`` and PNG figures, and ``DIR/report.md``
with the paper's numbers beside ours. The claims are asserted by the tests on
several seeds; a claim that does not hold is written in the report as such.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .config import SpacecraftConfig
from .estimators import make_estimator
from .metrics import detection_metrics, final_diagnosis
from .scenarios import get_scenario
from .simulation import SimRun, simulate

__all__ = ["SCENARIO_NAMES", "reproduce", "write_report"]

SCENARIO_NAMES = ("slew", "detection", "diagnosis", "comparison", "fdir")


# -- attitude (the core's quaternion and Euler conventions) -------------------

euler321_deg = _core.euler321_deg
angle_to_deg = _core.angle_between_deg


def _table2(flagged: np.ndarray) -> np.ndarray:
    """Paper Table 2 mode numbers of (n, 3) flag rows (-1 for three wheels)."""
    codes = {(): 0, (0,): 1, (1,): 2, (2,): 3, (0, 1): 4, (0, 2): 5, (1, 2): 6}
    return np.array([codes.get(tuple(np.flatnonzero(r)), -1) for r in flagged])


# -- running the methods ------------------------------------------------------


def _run_methods(run: SimRun, methods: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    return {m: make_estimator(run.spacecraft, m).run(*args) for m in methods}


def _diagnosis(
    result: dict[str, Any], wheel: int, start: float, stop: float, end: float
) -> dict[str, Any]:
    """The last confident cause decided for ``wheel`` in ``[start, stop)``,
    sized as the episode ends (:func:`memmae.metrics.final_diagnosis`)."""
    found = final_diagnosis(result, wheel, start, stop, end)
    if found is None:
        return {
            "cause": None,
            "cause_probability": None,
            "estimate": None,
            "estimate_std": None,
            "decided_at": None,
        }
    last, decided_at, estimate, std = found
    return {
        "cause": last[3],
        "cause_probability": last[4],
        "estimate": estimate,
        "estimate_std": std,
        "decided_at": decided_at,
    }


def reproduce(
    name: str, seed: int = 0, out: Path | None = None, figures: bool = True
) -> dict[str, Any]:
    """Runs one scenario; writes ``out/<name>/`` if ``out`` is given."""
    from . import plots

    if name == "fdir":  # not one of the paper's: recovery after isolation
        from .fdir import reproduce_fdir

        return reproduce_fdir(seed, out, figures)
    scenario = get_scenario(name)
    sc = SpacecraftConfig.reference()
    run = simulate(scenario, sc, seed=seed)
    metrics: dict[str, Any] = {"scenario": name, "seed": seed, "duration": float(run.t[-1])}
    d = None
    if out is not None:
        d = Path(out) / name
        d.mkdir(parents=True, exist_ok=True)
    fig_paths: list[Path] = []
    euler = euler321_deg(run.q_true)
    if name == "slew":
        target = _core.quat_from_euler_deg(*scenario.maneuver.euler_deg)
        err = angle_to_deg(run.q_true, target)
        outside = np.flatnonzero(err > 0.5)
        settle = (
            float(run.t[outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(run.t) else None
        )
        if not len(outside):
            settle = 0.0
        metrics.update(
            {
                "settle_time": settle,
                "peak_wheel_rpm": float(np.abs(run.wheel_speed_true).max() * 30 / math.pi),
                "final_error_deg": float(err[-1]),
            }
        )
        if d is not None and figures:
            fig_paths.append(
                plots.plot_attitude(
                    run.t, euler, run.w_true, d / "attitude.png", "Slew [0,0,0] -> [60,40,80] deg"
                )
            )
            fig_paths.append(
                plots.plot_wheel_speeds(
                    run.t,
                    run.wheel_speed_true,
                    d / "wheel_speeds.png",
                    "Reaction wheel speeds, slew",
                )
            )
    else:
        results = _run_methods(run, ("memmae", "emmae"))
        metrics["methods"] = {}
        for method, r in results.items():
            m = detection_metrics(run.t, r["flagged"], run.faulty, scenario.faults)
            if method == "memmae":
                for ev in m["events"]:
                    end = ev["end"] if ev["end"] is not None else math.inf
                    ev["diagnosis"] = {
                        str(w): _diagnosis(r, w, ev["onset"], end + 2.0, end) for w in ev["wheels"]
                    }
                if name == "diagnosis":
                    m.update(_diagnosis(r, 1, 0.0, math.inf, math.inf))
            m["ekf_steps"] = int(np.asarray(r["ekf_steps"]).sum())
            metrics["methods"][method] = m
        if d is not None and figures:
            if name in ("detection", "comparison"):
                title = "Reaction wheel speeds" + (
                    " (detection test)" if name == "detection" else " (evaluation test)"
                )
                fig_paths.append(
                    plots.plot_wheel_speeds(
                        run.t, run.wheel_speed_true, d / "wheel_speeds.png", title
                    )
                )
                modes = {"true": run.faulty, "MEMMAE": results["memmae"]["flagged"]}
                if name == "comparison":
                    modes["EMMAE"] = results["emmae"]["flagged"]
                fig_paths.append(
                    plots.plot_fault_modes(
                        run.t, modes, d / "fault_modes.png", f"Fault mode, {name}"
                    )
                )
            if name == "diagnosis":
                fig_paths.append(
                    plots.plot_attitude(
                        run.t,
                        euler,
                        run.w_true,
                        d / "attitude.png",
                        "Pointing to [40,-60,80] deg, RW1 viscous fault",
                    )
                )
                fig_paths.append(
                    plots.plot_wheel_speeds(
                        run.t,
                        run.wheel_speed_true,
                        d / "wheel_speeds.png",
                        "Reaction wheel speeds (diagnostics test)",
                    )
                )
                probs = results["memmae"]["probabilities"][:, 0, :]
                fig_paths.append(
                    plots.plot_cause_probabilities(
                        run.t,
                        probs,
                        d / "cause_probabilities.png",
                        "RW1 cause probabilities (MEMMAE step 2)",
                    )
                )
    metrics["figures"] = [p.name for p in fig_paths]
    if d is not None:
        (d / "metrics.json").write_text(
            json.dumps(metrics, indent=2, allow_nan=False, default=_json_default) + "\n"
        )
    return metrics


def _json_default(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(type(v).__name__)


# -- report -------------------------------------------------------------------


def _fmt(v: Any, unit: str = "", digits: int = 1) -> str:
    if v is None:
        return "missed"
    if isinstance(v, float):
        return f"{v:.{digits}f}{unit}"
    return f"{v}{unit}"


def write_report(results: dict[str, dict[str, Any]], out: Path) -> Path:
    """``out/report.md``: the paper's numbers and ours side by side."""
    lines = ["# memmae reproduction of the paper", ""]
    seeds = {r["seed"] for r in results.values()}
    lines.append(
        f"Seed {', '.join(map(str, sorted(seeds)))}; the reference spacecraft. "
        "Numbers are measured by `memmae reproduce`; a claim marked **not reproduced** does not hold here."
    )
    lines.append("")
    if "slew" in results:
        s = results["slew"]
        ok = s["settle_time"] is not None and s["settle_time"] < 30 and s["peak_wheel_rpm"] < 2500
        lines += [
            "## Slew (paper Figs. 4-6)",
            "",
            "| quantity | paper | memmae |",
            "|---|---|---|",
            f"| time to within 0.5 deg | < 30 s | {_fmt(s['settle_time'], ' s')} |",
            f"| peak wheel speed | < 2500 rpm | {_fmt(s['peak_wheel_rpm'], ' rpm', 0)} |",
            f"| final error | - | {s['final_error_deg']:.3f} deg |",
            "",
            f"Claim {'reproduced' if ok else '**not reproduced**'}. "
            "![attitude](slew/attitude.png) ![wheels](slew/wheel_speeds.png)",
            "",
        ]
    if "detection" in results:
        m = results["detection"]["methods"]
        lines += [
            "## Detection (paper Table 3, Fig. 8)",
            "",
            "| event | paper | MEMMAE delay | MEMMAE isolated | MEMMAE cleared at | EMMAE delay | EMMAE isolated |",
            "|---|---|---|---|---|---|---|",
        ]
        for a, b in zip(m["memmae"]["events"], m["emmae"]["events"], strict=False):
            wheels = "+".join(f"RW{w}" for w in a["wheels"])
            lines.append(
                f"| {wheels} {a['onset']:.0f}-{a['end']:.0f} s | found, max delay about 3 s | "
                f"{_fmt(a['delay'], ' s')} | {a['isolated']} | {_fmt(a['cleared_at'], ' s')} | "
                f"{_fmt(b['delay'], ' s')} | {b['isolated']} |"
            )
        lines += [
            "",
            f"MEMMAE: max delay {_fmt(m['memmae']['max_delay'], ' s')}, false alarms "
            f"{m['memmae']['false_alarms']}, isolation accuracy {m['memmae']['isolation_accuracy']:.3f}. "
            f"EMMAE: max delay {_fmt(m['emmae']['max_delay'], ' s')}, false alarms {m['emmae']['false_alarms']}, "
            f"isolation accuracy {m['emmae']['isolation_accuracy']:.3f}.",
            "",
            "![modes](detection/fault_modes.png) ![wheels](detection/wheel_speeds.png)",
            "",
        ]
    if "diagnosis" in results:
        m = results["diagnosis"]["methods"]["memmae"]
        ev = m["events"][0]
        ok = (
            m["cause"] == "b"
            and (m["cause_probability"] or 0) > 0.9
            and m["estimate"] is not None
            and abs(m["estimate"] - 4e-4) < 0.2 * 4e-4
        )
        lines += [
            "## Diagnosis (paper Table 4, Figs. 9-11)",
            "",
            "| quantity | paper | memmae |",
            "|---|---|---|",
            f"| RW1 flagged | 2 s | {_fmt(ev['flagged_at']['1'], ' s')} |",
            f"| cause | b | {m['cause']} (p = {_fmt(m['cause_probability'], '', 3)}) |",
            f"| b estimate (true 4e-4) | - | {m['estimate']:.3e} N m s/rad |"
            if m["estimate"] is not None
            else "| b estimate | - | missed |",
            f"| decided at | after 2 s | {_fmt(m['decided_at'], ' s')} |",
            "",
            f"Claim {'reproduced' if ok else '**not reproduced**'}. "
            "![probabilities](diagnosis/cause_probabilities.png) ![attitude](diagnosis/attitude.png) "
            "![wheels](diagnosis/wheel_speeds.png)",
            "",
        ]
    if "comparison" in results:
        m = results["comparison"]["methods"]
        e1, e2 = m["emmae"]["events"], m["memmae"]["events"]
        paper = [("17.60", "14.5", "RW1", "RW1"), ("45.3", "44.2", "RW3", "RW2-RW3")]
        lines += [
            "## EMMAE vs MEMMAE (paper Tables 5-6, Fig. 13)",
            "",
            "| fault | feature | EMMAE paper | EMMAE ours | MEMMAE paper | MEMMAE ours |",
            "|---|---|---|---|---|---|",
        ]
        for k, (ea, ma) in enumerate(zip(e1, e2, strict=False)):
            p = paper[k] if k < len(paper) else ("-", "-", "-", "-")
            first_e = min((v for v in ea["flagged_at"].values() if v is not None), default=None)
            first_m = min((v for v in ma["flagged_at"].values() if v is not None), default=None)
            flagged_e = (
                "-".join(f"RW{w}" for w, v in ea["flagged_at"].items() if v is not None) or "none"
            )
            flagged_m = (
                "-".join(f"RW{w}" for w, v in ma["flagged_at"].items() if v is not None) or "none"
            )
            causes = "-".join(sorted({d["cause"] or "?" for d in ma["diagnosis"].values()}))
            span = f"{ea['onset']:.0f}-{ea['end']:.0f} s"
            lines.append(
                f"| {span} | responsive time | {p[0]} s | {_fmt(first_e, ' s')} | {p[1]} s | {_fmt(first_m, ' s')} |"
            )
            lines.append(
                f"| {span} | faulty actuators | {p[2]} | {flagged_e} | {p[3]} | {flagged_m} |"
            )
            lines.append(f"| {span} | cause | - | - | K | {causes} |")
        both_found = all(v is not None for v in e2[-1]["flagged_at"].values())
        faster = all(
            (
                min((v for v in a["flagged_at"].values() if v is not None), default=math.inf)
                < min((v for v in b["flagged_at"].values() if v is not None), default=math.inf)
            )
            for a, b in zip(e2, e1, strict=False)
        )
        lines += [
            "",
            f"MEMMAE responds faster than EMMAE on every event: {'yes' if faster else '**not reproduced**'} "
            "(our EMMAE bank uses the gyro and the tachometers and reacts within a sample or two). "
            "MEMMAE finds both wheels of the simultaneous fault, EMMAE at most one: "
            f"{'yes' if both_found and m['emmae']['max_simultaneous'] <= 1 else '**not reproduced**'} "
            f"(EMMAE flagged at most {m['emmae']['max_simultaneous']} wheel at once).",
            f"EKF steps over the run: MEMMAE {m['memmae']['ekf_steps']}, EMMAE {m['emmae']['ekf_steps']}.",
            "",
            "![modes](comparison/fault_modes.png) ![wheels](comparison/wheel_speeds.png)",
            "",
        ]
    if "fdir" in results:
        f = results["fdir"]
        lines += [
            "## Recovery after isolation (not in the paper)",
            "",
            "Each case flown healthy, with the fault and FDIR in the loop (MEMMAE and the "
            "core's recovery step), and with the fault and no recovery. Settle: time until "
            "the pointing error stays within 0.5 deg; peak and RMS error from the fault's "
            "onset to the end.",
            "",
            "| case | run | settle | peak error | RMS error | peak wheel speed | reconfiguration |",
            "|---|---|---|---|---|---|---|",
        ]
        for name in ("pyramid_dead", "gain", "viscous"):
            c = f[name]
            moves = ", ".join(
                f"RW{r['wheel']} {r['action']} at {r['t']:.1f} s" for r in c["reconfigurations"]
            )
            for k, label in (
                ("healthy", "healthy"),
                ("with_fdir", "fault, FDIR"),
                ("without_fdir", "fault, no FDIR"),
            ):
                m = c[k]
                lines.append(
                    f"| {name} | {label} | "
                    f"{'never' if m['settle_time'] is None else _fmt(m['settle_time'], ' s')} | "
                    f"{m['peak_error_deg']:.2f} deg | {m['rms_error_deg']:.2f} deg | "
                    f"{m['peak_wheel_rpm']:.0f} rpm | {moves if k == 'with_fdir' else ''} |"
                )
        dead, gain = f["pyramid_dead"], f["gain"]
        h, w = dead["healthy"]["settle_time"], dead["with_fdir"]["settle_time"]
        ok_dead = h is not None and w is not None and w <= 1.3 * h
        ok_gain = gain["with_fdir"]["rms_error_deg"] <= 1.5 * gain["healthy"]["rms_error_deg"]
        lines += [
            "",
            f"Pyramid, wheel dead mid-slew: settles within 1.3 x the healthy slew: "
            f"{'yes' if ok_dead else '**no**'}. Gain 0.3 on the pyramid: RMS error within "
            f"1.5 x healthy: {'yes' if ok_gain else '**no**'}.",
            "",
            "![dead](fdir/pyramid_dead.png) ![gain](fdir/gain.png) ![viscous](fdir/viscous.png)",
            "",
        ]
    path = Path(out) / "report.md"
    path.write_text("\n".join(lines))
    return path
