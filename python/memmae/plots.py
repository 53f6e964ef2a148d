"""Figures like the paper's (matplotlib, PNG). Axes carry units; wheels are RW1..RWN."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .estimators import CAUSE_LETTERS, names_causes

__all__ = [
    "CAUSE_STYLES",
    "fault_mode_labels",
    "plot_attitude",
    "plot_cause_probabilities",
    "plot_fault_modes",
    "plot_wheel_speeds",
    "wheel_colour",
]

RPM_PER_RAD_S = 30.0 / np.pi


def _figure(rows: int = 1) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, 1, figsize=(8, 3.2 * rows), sharex=True, squeeze=False)
    return fig, axes[:, 0]


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_attitude(
    t: np.ndarray, euler_deg: np.ndarray, rates: np.ndarray, path: Path, title: str
) -> Path:
    """Euler angles (deg) and body rates (deg/s) over time (paper Figs. 4-5, 9)."""
    fig, (a, b) = _figure(2)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        a.plot(t, euler_deg[:, i], label=name)
        b.plot(t, np.degrees(rates[:, i]), label=f"$\\omega_{'xyz'[i]}$")
    a.set_ylabel("Euler angle (deg)")
    b.set_ylabel("body rate (deg/s)")
    b.set_xlabel("time (s)")
    a.set_title(title)
    for ax in (a, b):
        ax.grid(alpha=0.3)
        _outside_legend(ax)
    return _save(fig, path)


def plot_wheel_speeds(t: np.ndarray, speeds: np.ndarray, path: Path, title: str) -> Path:
    """Wheel speeds (rpm) over time (paper Figs. 6-7, 10, 12)."""
    fig, (a,) = _figure(1)
    for i in range(speeds.shape[1]):
        a.plot(t, speeds[:, i] * RPM_PER_RAD_S, color=wheel_colour(i), label=f"RW{i + 1}")
    a.set_xlabel("time (s)")
    a.set_ylabel("wheel speed (rpm)")
    a.set_title(title)
    a.grid(alpha=0.3)
    _outside_legend(a)
    return _save(fig, path)


def wheel_colour(i: int) -> str:
    """Colour of wheel ``i`` (0-based) in every figure: matplotlib's ``Ci``."""
    return f"C{i % 10}"


#: Line style of each cause's probability curve.
CAUSE_STYLES = {"K": "-", "b": "--", "c": ":", "bias": "-."}


def _outside_legend(ax: Any, **kw: Any) -> None:
    """A legend right of the axes, never over the data."""
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small", **kw)


def fault_mode_labels(flags: dict[str, np.ndarray]) -> tuple[list[str], dict[str, np.ndarray]]:
    """The fault modes in ``flags`` (name -> (n, N) booleans), named by
    their faulty wheels (``none``, ``RW1``, ``RW1+RW2``), fewest wheels
    first, and each array as indices into those names."""
    rows = {
        k: [tuple(np.flatnonzero(r) + 1) for r in np.asarray(v, dtype=bool)]
        for k, v in flags.items()
    }
    modes = sorted({m for r in rows.values() for m in r}, key=lambda m: (len(m), m))
    names = ["none" if not m else "+".join(f"RW{w}" for w in m) for m in modes]
    index = {m: i for i, m in enumerate(modes)}
    return names, {k: np.array([index[m] for m in r]) for k, r in rows.items()}


def plot_fault_modes(t: np.ndarray, flags: dict[str, np.ndarray], path: Path, title: str) -> Path:
    """Fault mode over time, true and detected (paper Figs. 8, 13): which
    wheels are faulty (the first entry of ``flags``, the truth) and which
    each method flags, one panel per method."""
    names, index = fault_mode_labels(flags)
    keys = list(flags)
    fig, axes = _figure(max(len(keys) - 1, 1))
    fig.set_size_inches(9, 2.2 + 0.35 * len(names) * len(axes))
    for j, (ax, name) in enumerate(zip(axes, keys[1:], strict=False)):
        ax.step(t, index[keys[0]], where="post", color="0.6", lw=4, label=f"{keys[0]} faults")
        ax.step(t, index[name], where="post", color=f"C{3 + j}", lw=1.4, label=f"{name} flags")
        ax.set_yticks(range(len(names)), names)
        ax.set_ylim(-0.5, len(names) - 0.5)
        ax.set_ylabel("faulty wheels")
        ax.grid(alpha=0.3)
        _outside_legend(ax)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_cause_probabilities(
    t: np.ndarray, probabilities: np.ndarray, path: Path, title: str
) -> Path:
    """Cause probabilities of one wheel's bank over time (paper Fig. 11)."""
    fig, (a,) = _figure(1)
    a.plot(t, probabilities[:, 0], color="0.5", lw=2, label="no fault")
    for j, name in enumerate(CAUSE_LETTERS, start=1):
        a.plot(t, probabilities[:, j], color=f"C{j}", ls=CAUSE_STYLES[name], label=name)
    a.set_xlabel("time (s)")
    a.set_ylabel("probability")
    a.set_ylim(-0.02, 1.02)
    a.set_title(title)
    a.grid(alpha=0.3)
    _outside_legend(a)
    return _save(fig, path)


def plot_diagnosis(diag: Any, path: Path) -> Path:
    """``memmae diagnose`` report: wheel speeds and commands, each wheel's
    state (flagged, held), and step 2's cause probabilities. Each wheel has
    one colour in every panel (:func:`wheel_colour`), each cause one line
    style (:data:`CAUSE_STYLES`); legends sit right of the data."""
    tel = diag.telemetry
    n = tel.wheel_count
    fig, (a, b, c, d) = _figure(4)
    fig.set_size_inches(10, 11)
    # samples the estimator's screen rejected are not data: not drawn
    rejected = diag.status["rejected"].to_numpy(dtype=bool)
    speeds = np.where(rejected[:, None], np.nan, tel.wheel_speed)
    for i in range(n):
        colour = wheel_colour(i)
        a.plot(tel.t, speeds[:, i] * RPM_PER_RAD_S, color=colour, label=f"RW{i + 1}")
        b.plot(tel.t, tel.cmd[:, i], color=colour, label=f"RW{i + 1}")
        state = diag.status[f"rw{i + 1}_state"].to_numpy()
        for value, lw, alpha, what in (("flagged", 9, 1.0, "flagged"), ("held", 9, 0.35, "held")):
            band = np.where(state == value, float(i + 1), np.nan)
            label = f"RW{i + 1} {what}" if (state == value).any() else None
            c.plot(
                tel.t, band, color=colour, lw=lw, alpha=alpha, solid_capstyle="butt", label=label
            )
    a.set_ylabel("wheel speed (rpm)")
    b.set_ylabel("command (N m)")
    c.set_ylabel("wheel state")
    c.set_yticks(range(1, n + 1), [f"RW{i + 1}" for i in range(n)])
    c.set_ylim(0.4, n + 0.6)
    probs = diag.result["probabilities"]
    for i in range(n):
        colour = wheel_colour(i)
        if np.isfinite(probs[:, i, 1:]).any():
            for j, cause in enumerate(CAUSE_LETTERS, start=1):
                d.plot(
                    tel.t,
                    probs[:, i, j],
                    color=colour,
                    ls=CAUSE_STYLES[cause],
                    label=f"RW{i + 1} {cause}",
                )
        elif np.isfinite(probs[:, i, 0]).any():
            d.plot(tel.t, 1.0 - probs[:, i, 0], color=colour, label=f"RW{i + 1} faulty")
    d.set_ylabel("probability (step 2)")
    d.set_ylim(-0.02, 1.02)
    d.set_xlabel("time (s)")
    name = Path(tel.source).name if tel.source else "telemetry"
    a.set_title(f"memmae diagnose ({diag.method}): {name}")
    for ax in (a, b, c, d):
        ax.grid(alpha=0.3)
        _outside_legend(ax, ncol=1 if ax is not d else max(1, n // 4))
    return _save(fig, path)


def plot_summary(faults: dict[str, Any], summary: dict[str, Any], path: Path) -> Path:
    """Detection rate per observability class, delay distributions, cause
    confusion matrix (MEMMAE), ROC curve; ``faults`` is each method's
    faults as the campaign summary keeps them (``columns``, ``label_values``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (o, k, a, b, c) = plt.subplots(1, 5, figsize=(25, 4.5))
    methods = sorted(summary["methods"])
    width = 0.8 / max(len(methods), 1)

    def bars(ax: Any, key: str, groups: list[str], title: str) -> None:
        for j, method in enumerate(methods):
            by = summary["methods"][method].get(key, {})
            rates = [(by.get(g) or {}).get("detection_rate") or 0.0 for g in groups]
            ax.bar(np.arange(len(groups)) + j * width, rates, width, label=method.upper())
        ax.set_xticks(np.arange(len(groups)) + 0.4 - width / 2, groups, rotation=20)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("detection rate")
        ax.set_title(title)
        ax.legend()

    bars(
        o,
        "by_observability",
        ["observable", "marginal", "unobservable"],
        "Detection by observability class",
    )
    kinds = sorted(
        {g for v in summary["methods"].values() for g in v.get("by_kind", {}) if g != "all"}
    )
    bars(k, "by_kind", kinds, "Detection by fault kind")
    for method, fs in sorted(faults.items()):
        delays = fs.columns["delay"][~np.isnan(fs.columns["delay"])]
        if len(delays):
            a.hist(delays, bins=30, alpha=0.6, label=method.upper())
    a.set_xlabel("detection delay (s)")
    a.set_ylabel("faults")
    a.set_title("Detection delay")
    a.legend()
    causes = list(CAUSE_LETTERS)
    cols = causes + ["ambiguous", "undecided", "missed"]
    mat = np.zeros((len(causes), len(cols)))
    causal = [m for m in sorted(faults) if names_causes(m)]
    for fs in [faults[m] for m in causal[:1]]:
        found = ~np.isnan(fs.columns["delay"])
        pairs = zip(
            fs.label_values("cause_true"), fs.label_values("cause_decided"), found, strict=True
        )
        for true, decided, hit in pairs:
            r = causes.index(true)
            if not hit:
                k = cols.index("missed")
            elif decided is None:
                k = cols.index("undecided")
            elif "|" in decided:
                k = cols.index("ambiguous")
            else:
                k = cols.index(decided)
            mat[r, k] += 1
    b.imshow(mat, cmap="Blues")
    b.set_xticks(range(len(cols)), cols, rotation=30)
    b.set_yticks(range(len(causes)), causes)
    for (i, j), v in np.ndenumerate(mat):
        b.text(j, i, f"{int(v)}", ha="center", va="center")
    b.set_xlabel("decided cause")
    b.set_ylabel("true cause")
    b.set_title(f"{causal[0].upper() if causal else 'no'} cause confusion")
    with_roc = [m for m, v in summary["methods"].items() if v.get("roc")]
    roc = summary["methods"][with_roc[0]]["roc"] if with_roc else []
    if roc:
        c.plot([p["false_alarms_per_hour"] for p in roc], [p["detection_rate"] for p in roc], "o-")
        # one label per distinct point (settings that give the same point
        # share it), staggered below and right so that neighbours do not overlap
        points: dict[tuple[float, float], list[str]] = {}
        for p in roc:
            xy = (p["false_alarms_per_hour"], p["detection_rate"])
            points.setdefault(xy, []).append(f"{p['false_alarm_rate_setting']:g}")
        for j, (xy, settings) in enumerate(points.items()):
            c.annotate(
                ", ".join(settings) + "/h",
                xy,
                xytext=(6, -12 - 11 * (j % 3)),
                textcoords="offset points",
                fontsize="small",
                arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.5},
            )
        c.set_xscale("symlog", linthresh=1e-3)
    c.set_xlabel("realized false alarms per healthy wheel-hour (labels: setting)")
    c.set_ylabel("detection rate")
    c.set_title(f"{with_roc[0].upper() if with_roc else ''} ROC over the false-alarm setting")
    c.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_fdir(
    name: str, runs: dict[str, Any], errors: dict[str, np.ndarray], case: dict[str, Any], path: Path
) -> Path:
    """``reproduce fdir``: pointing error healthy / with / without recovery,
    and the wheel torque commands with and without, reconfigurations marked."""
    fig, (a, b, c) = _figure(3)
    styles = {
        "healthy": ("0.5", "-"),
        "with_fdir": ("tab:green", "-"),
        "without_fdir": ("tab:red", "--"),
    }
    labels = {
        "healthy": "healthy",
        "with_fdir": "fault, with FDIR",
        "without_fdir": "fault, no FDIR",
    }
    for k, err in errors.items():
        color, ls = styles[k]
        a.semilogy(runs[k].t, np.maximum(err, 1e-4), color=color, ls=ls, label=labels[k])
    a.axhline(0.5, color="k", lw=0.6, ls=":")
    a.set_ylabel("pointing error (deg)")
    f = case["fault"]
    for ax in (a, b, c):
        ax.axvline(f["onset"], color="tab:red", lw=0.8, alpha=0.6)
        for r in case["reconfigurations"]:
            ax.axvline(r["t"], color="tab:green", lw=0.8, alpha=0.8)
    n = runs["with_fdir"].wheel_count
    for ax, k in ((b, "with_fdir"), (c, "without_fdir")):
        for i in range(n):
            ax.plot(runs[k].t, runs[k].cmd[:, i], color=wheel_colour(i), label=f"RW{i + 1}")
        ax.set_ylabel(f"command (N m)\n{labels[k]}")
    c.set_xlabel("time (s)")
    moves = ", ".join(
        f"RW{r['wheel']} {r['action']} at {r['t']:.1f} s" for r in case["reconfigurations"]
    )
    a.set_title(
        f"{name}: RW{f['wheel']} {f['kind']} from {f['onset']:g} s; {moves or 'no reconfiguration'}"
    )
    for ax in (a, b, c):
        ax.grid(alpha=0.3)
        ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize="small")
    return _save(fig, path)
