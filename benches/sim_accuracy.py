"""The simulator's integration error and time per run at several steps.

``python benches/sim_accuracy.py [--runs N] [--seed S]``: simulates the
first ``N`` runs of the campaign of seed ``S`` (120 s fault runs, both
spacecraft) with 1 ms RK4 steps everywhere (the reference) and with each
``(plant_dt, smooth_dt)`` pair below, and prints the largest difference
from the reference in the true wheel speeds and body rates over all runs,
with the mean time to simulate a run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from memmae.campaign import scenarios
from memmae.simulation import Simulator, sample_count

#: (plant_dt, smooth_dt) pairs: the longer step alone, 10 ms everywhere
#: (the earlier releases), the default, and 5 ms near rest.
STEPS = ((0.001, 0.05), (0.01, 0.01), (0.01, 0.05), (0.005, 0.05))


def simulate(spec: scenarios.RunSpec, plant_dt: float, smooth_dt: float) -> tuple[dict, float]:
    """One run's arrays at the given steps, and the seconds it took."""
    plant = spec.plant()
    sim = Simulator(
        plant,
        spec.scenario.maneuvers,
        spec.scenario.faults,
        seed=spec.sim_seed,
        plant_dt=plant_dt,
        smooth_dt=smooth_dt,
    )
    n = sample_count(spec.scenario.duration, plant.sensors.dt)
    t0 = time.perf_counter()
    run = sim.run(n)
    return run.arrays, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=163)
    a = ap.parse_args()
    scenarios.LONG_SHARE = 0.0
    worst = {k: [0.0, 0.0, 0.0] for k in STEPS}
    for i in range(a.runs):
        spec = scenarios.generate(a.seed, i)
        ref, _ = simulate(spec, 0.001, 0.001)
        for k in STEPS:
            arr, seconds = simulate(spec, *k)
            w = worst[k]
            w[0] = max(w[0], float(np.abs(arr["wheel_speed_true"] - ref["wheel_speed_true"]).max()))
            w[1] = max(w[1], float(np.abs(arr["w_true"] - ref["w_true"]).max()))
            w[2] += seconds
    print(f"{a.runs} runs of seed {a.seed}, against 1 ms steps everywhere:")
    print("plant_dt smooth_dt  max |dW| rad/s  max |dw| rad/s  ms per run")
    for (p, s), (dw, db, seconds) in worst.items():
        print(f"{p:8.3f} {s:9.3f}  {dw:14.2e}  {db:14.2e}  {seconds / a.runs * 1e3:10.2f}")


if __name__ == "__main__":
    main()
