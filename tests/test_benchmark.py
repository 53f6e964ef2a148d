"""The benchmark's reference bank is the same bank; ``memmae bench`` runs."""

from __future__ import annotations

import json
from pathlib import Path

import memmae
import numpy as np
import pytest
from memmae.benchmark import _build_kernels, _Params
from memmae.cli import main


def test_numpy_reference_bank_equals_memmae_emmae() -> None:
    # an independent NumPy implementation of the same EMMAE bank, through a
    # dead-wheel fault: the probabilities agree to rounding
    cfg = memmae.SpacecraftConfig.reference()
    run = memmae.simulate(memmae.get_scenario("comparison"), cfg, seed=1, duration=20)
    p = _Params(cfg)
    z = np.hstack([run.gyro, run.wheel_speed])
    step = _build_kernels(lambda f: f)
    x, ps, probs = p.initial(z[0])
    e = memmae.Emmae(cfg)
    e.step(run.t[0], run.gyro[0], run.wheel_speed[0], run.cmd[0])
    worst = 0.0
    for k in range(1, len(run.t)):
        step(x, ps, probs, run.cmd[k - 1], z[k], p.dt, p.Q, p.r, p.floor, *p.args())
        o = e.step(run.t[k], run.gyro[k], run.wheel_speed[k], run.cmd[k])
        worst = max(worst, float(np.abs(np.array(o.hypothesis_probabilities) - probs).max()))
        assert np.allclose(o.fused_state, probs @ x[:, :6], rtol=1e-9, atol=1e-12)
    assert worst < 1e-9
    assert o.faulty_wheels == [1]  # RW1 dead from 14 s


def test_bench_quick_writes_every_key(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    for key in (
        "memmae_step_us",
        "memmae_flagged_step_us",
        "emmae_step_us",
        "emmae_full_step_us",
        "python_step_overhead_us",
        "batch_samples_per_s",
        "filterpy_bank_step_us",
        "numpy_bank_step_us",
        "numba_bank_step_us",
        "ratio_filterpy_over_memmae_bank",
        "ratio_emmae_full_over_memmae_nominal",
        "simulate_diagnose_detection_ms",
    ):
        assert key in res, key
    assert res["memmae_step_us"] > 0 and res["batch_samples_per_s"] > 0


@pytest.mark.parametrize("full", [False, True])
def test_the_fair_numba_peer_is_the_same_mathematics(full: bool) -> None:
    # the kernel's plain-Python source (what numba compiles) against the core
    import numpy as np
    from memmae import SpacecraftConfig, get_scenario, simulate
    from memmae._core import Emmae
    from memmae.fair_kernel import fair_bank_inputs, fair_bank_run, kernel_arguments

    cfg = SpacecraftConfig.reference()
    run = simulate(get_scenario("comparison"), cfg, seed=0)
    sl = slice(138, 170)  # RW1 dead from 14 s: the bank moves
    t, g, w, c = run.t[sl], run.gyro[sl], run.wheel_speed[sl], run.cmd[sl]
    p = fair_bank_inputs(cfg, full)
    out = np.zeros((len(t), len(p["kind"])))
    fair_bank_run(t, np.hstack([g, w]), c, *kernel_arguments(p), out)
    ref = Emmae(cfg, full=full).run(t, g, w, c)["hypothesis_probabilities"]
    assert np.abs(ref - out).max() < 1e-12
    assert (ref.argmax(1) == out.argmax(1)).all()
    assert out[-1].max() > 0.9  # the data decided something: not a trivial match
