"""The ROC sweep's time per sample: ``python benches/sweep_timing.py``
simulates the first 100 fault runs (120 s) of campaign seed 163, then
times ``detection_sweep`` at the campaign's six settings over all of them,
three passes, and prints the best pass in microseconds per sample."""

from __future__ import annotations

import time

from memmae.campaign import scenarios
from memmae.campaign.evaluation import ROC_RATES
from memmae.estimators import detection_sweep
from memmae.simulation import simulate


def main() -> None:
    scenarios.LONG_SHARE = 0.0
    data = []
    for i in range(100):
        spec = scenarios.generate(163, i)
        run = simulate(spec.scenario, spec.plant(), seed=spec.sim_seed)
        data.append((spec.model(), (run.t, run.gyro, run.wheel_speed, run.cmd)))
    samples = sum(len(args[0]) for _, args in data)
    passes = []
    for _ in range(3):
        t0 = time.perf_counter()
        for model, args in data:
            detection_sweep(model, ROC_RATES, *args)
        passes.append((time.perf_counter() - t0) / samples * 1e6)
    print(f"sweep of {len(ROC_RATES)} settings: {min(passes):.3f} us a sample (best of 3)")


if __name__ == "__main__":
    main()
