"""Per-sample cost of the estimators from Python (batch ``run()`` and
``step()``), to compare two builds side by side:
``python benches/interface_timing.py LABEL`` with each build's Python."""

import sys
import time

import memmae

cfg = memmae.SpacecraftConfig.reference()
run = memmae.simulate(memmae.get_scenario("detection"), cfg, seed=0)
args = (run.t, run.gyro, run.wheel_speed, run.cmd)
nom = memmae.simulate(memmae.get_scenario("nofault"), cfg, seed=0)
nargs = (nom.t, nom.gyro, nom.wheel_speed, nom.cmd)


def best(f, n=15):
    b = 1e9
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        b = min(b, time.perf_counter() - t0)
    return b


res = {
    "memmae_nominal_run_us": best(lambda: memmae.Memmae(cfg).run(*nargs)) / len(nom.t) * 1e6,
    "memmae_detection_run_us": best(lambda: memmae.Memmae(cfg).run(*args)) / len(run.t) * 1e6,
    "emmae_run_us": best(lambda: memmae.Emmae(cfg).run(*args)) / len(run.t) * 1e6,
    "emmae_full_run_us": best(lambda: memmae.Emmae(cfg, full=True).run(*args)) / len(run.t) * 1e6,
}
m = memmae.Memmae(cfg)
t0 = time.perf_counter()
for k in range(len(nom.t)):
    m.step(nom.t[k], nom.gyro[k], nom.wheel_speed[k], nom.cmd[k])
res["memmae_nominal_step_us"] = (time.perf_counter() - t0) / len(nom.t) * 1e6
print(sys.argv[1] if len(sys.argv) > 1 else "", {k: round(v, 3) for k, v in res.items()})
