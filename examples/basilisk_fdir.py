"""A Basilisk flight with memmae in the loop: the 4-wheel pyramid on
memmae's sinusoidal maneuver, RW1's motor dies at 30 s; memmae flags it,
decides `K` (dead), and its RWAvailabilityMsg takes the wheel out of
Basilisk's torque mapping. Plots the wheel speeds and memmae's decisions.

    .venv-basilisk/bin/python examples/basilisk_fdir.py out/basilisk/example.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from memmae.basilisk import build  # noqa: E402
from memmae.plots import wheel_colour  # noqa: E402
from memmae.scenarios import FaultSpec, Maneuver  # noqa: E402


def main(out: Path) -> None:
    flight = build(
        "pyramid4", Maneuver(), [FaultSpec(1, "dead", 30.0, None)], 90.0, fdir=True
    ).run()
    frame = flight.memmae.telemetry_frame()
    states = np.array([r["state"] for r in flight.memmae.reports])
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for i in range(flight.config.wheel_count):
        a.plot(
            frame.t,
            frame[f"rw{i + 1}_speed"] * 30 / np.pi,
            color=wheel_colour(i),
            label=f"RW{i + 1}",
        )
        b.plot(frame.t, np.where(states[:, i] > 0, i + 1, np.nan), lw=8, color=wheel_colour(i))
    for t, wheel, event, cause, *_ in flight.memmae.events:
        if event in ("flagged", "diagnosed"):
            b.annotate(
                f"{event} {cause or ''}", (t, wheel), xytext=(4, 6), textcoords="offset points"
            )
            print(f"{t:6.1f} s  RW{wheel} {event} {cause or ''}")
    a.axvline(30.0, color="tab:red", lw=0.8)
    a.set_ylabel("wheel speed (rpm)")
    a.legend(loc="center left", bbox_to_anchor=(1.0, 0.5))
    b.set_yticks(range(1, 5), [f"RW{i}" for i in range(1, 5)])
    b.set_ylabel("flagged")
    b.set_xlabel("time (s)")
    a.set_title("Basilisk, pyramid, RW1 dead at 30 s; memmae in the loop (FDIR on)")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/basilisk/example.png"))
