"""Step 1 from Python (issue: detection): the observability score against a
hand computation, episode counts, held wheels in run() and status.csv, the
false-alarm-rate option and its errors."""

from __future__ import annotations

import math
from pathlib import Path

import memmae
import numpy as np
import pandas as pd
import pytest
from memmae import SpacecraftConfig
from memmae.cli import main
from memmae.metrics import (
    clear_delay,
    detection_metrics,
    episode_counts,
    fault_scores,
    ideal_delay,
    observability,
    observability_class,
    rest_share,
    roc_counts,
    sample_interval,
)
from memmae.scenarios import FaultSpec, Maneuver, Scenario

WHEEL = SpacecraftConfig.reference().wheels[0]
FLOOR = math.sqrt(2.0) * WHEEL.inertia * 0.05


def test_observability_of_a_bias_on_a_fast_wheel_by_hand() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    speed = np.full_like(t, 100.0)
    fault = FaultSpec(1, "bias", 10.0, 20.0, 0.01)
    score = observability(t, fault, WHEEL, 0.05, 0.05, speed, np.zeros_like(t), 0.5)
    # 100 samples of 0.01 N m less half the friction at 100 rad/s
    tau_f = 4e-6 * 100 + math.tanh(100 / 0.05) * (2e-3 + 1e-3 * math.exp(-((100 / 5) ** 2)))
    expected = (0.01 - 0.5 * tau_f) * 10.0 / FLOOR
    assert score == pytest.approx(expected, rel=1e-9)
    assert observability_class(score) == "observable"
    # the sample interval handed in (a campaign computes it once a run)
    # is the one the score finds for itself, and it is what scales it
    args = (t, fault, WHEEL, 0.05, 0.05, speed, np.zeros_like(t), 0.5)
    assert observability(*args, dt=sample_interval(t)) == score
    assert observability(*args, dt=0.2) == pytest.approx(2.0 * score, rel=1e-9)


def test_a_dead_wheel_without_command_and_viscous_friction_at_rest_are_unobservable() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    dead = FaultSpec(1, "dead", 5.0, None)
    cmd = np.where(t < 5.0, 0.05, 0.0)
    assert observability(t, dead, WHEEL, 0.05, 0.05, np.full_like(t, 50.0), cmd, 0.5) == 0.0
    visc = FaultSpec(1, "viscous", 5.0, None, 4e-4)
    rest = np.full_like(t, 1e-3)
    score = observability(t, visc, WHEEL, 0.05, 0.05, rest, np.zeros_like(t), 0.5)
    assert observability_class(score) == "unobservable"
    # the same fault at speed, 60 samples at +200 rad/s then 40 at -200:
    # the one-signed 60-sample stretch is the best window
    t2 = np.arange(0.0, 10.0, 0.1)
    fast = np.where(np.arange(100) < 60, 200.0, -200.0)
    visc = FaultSpec(1, "viscous", 0.0, None, 4e-4)
    s2 = observability(t2, visc, WHEEL, 0.05, 0.05, fast, np.zeros_like(t2), 0.5)
    per_sample = (4e-4 - 4e-6) * 200 - 0.5 * (4e-6 * 200 + 2e-3)
    assert s2 == pytest.approx(per_sample * 0.1 * 60 / FLOOR, rel=1e-9)


def test_a_fault_friction_could_hold_at_rest_is_unobservable_by_hand() -> None:
    # a dead wheel resting at 0.01 rad/s under 2 mN m for 10 s: its torque
    # deficit less half the friction integrates to 24 noise floors, so the score
    # without stiction calls it observable; but a healthy wheel would sit
    # at W_eps atanh(u / (c + d)) ~ 0.04 rad/s, held by friction, so with
    # the allowance of friction's hold at rest (1.5 x 3 mN m) it scores 0
    t = np.arange(0.0, 20.0, 0.1)
    dead = FaultSpec(1, "dead", 5.0, 15.0)
    rest = np.full_like(t, 0.01)
    cmd = np.full_like(t, 2e-3)
    literal = observability(t, dead, WHEEL, 0.05, 0.05, rest, cmd, 0.5, stiction=False)
    tau_f = 4e-6 * 0.01 + math.tanh(0.01 / 0.05) * (2e-3 + 1e-3 * math.exp(-((0.01 / 5) ** 2)))
    assert literal == pytest.approx((2e-3 - 0.5 * tau_f) * 10.0 / FLOOR, rel=1e-6)
    assert observability_class(literal) == "observable"
    assert observability(t, dead, WHEEL, 0.05, 0.05, rest, cmd, 0.5) == 0.0
    # a command beyond the hold would break a healthy wheel away: the
    # excess over the hold counts
    big = np.full_like(t, 0.01)
    score = observability(t, dead, WHEEL, 0.05, 0.05, rest, big, 0.5)
    assert score == pytest.approx((0.01 - 1.5 * 3e-3) * 10.0 / FLOOR, rel=1e-6)
    # on a moving wheel both scores agree
    fast = np.full_like(t, 50.0)
    assert observability(t, dead, WHEEL, 0.05, 0.05, fast, big, 0.5) == observability(
        t, dead, WHEEL, 0.05, 0.05, fast, big, 0.5, stiction=False
    )


def test_ideal_delay_by_hand() -> None:
    # a 5 mN m bias from 10 s at 100 rad/s: 5e-4 N m s per sample against
    # h noise floors; the m-th interval after the onset is seen at 10 + m dt
    t = np.round(np.arange(0.0, 30.0, 0.1), 10)
    speed = np.full_like(t, 100.0)
    cmd = np.zeros_like(t)
    h = 6.37
    m = math.ceil(h * FLOOR / (5e-3 * 0.1))
    bias = FaultSpec(1, "bias", 10.0, 20.0, 5e-3)
    d = ideal_delay(t, bias, WHEEL, 0.05, 0.05, speed, cmd, h)
    assert d == pytest.approx(m * 0.1, abs=1e-9)
    # the sign does not matter; a fault too small for its window is never seen
    neg = FaultSpec(1, "bias", 10.0, 20.0, -5e-3)
    assert ideal_delay(t, neg, WHEEL, 0.05, 0.05, speed, cmd, h) == pytest.approx(d)
    tiny = FaultSpec(1, "bias", 10.0, 11.0, 5e-3)
    assert ideal_delay(t, tiny, WHEEL, 0.05, 0.05, speed, cmd, h) is None
    # a viscous fault on a wheel decelerating through zero waits for speed
    slow = np.interp(t, [10.0, 12.0, 16.0], [4.0, 0.0, -8.0])
    visc = FaultSpec(1, "viscous", 10.0, None, 8e-4)
    late = ideal_delay(t, visc, WHEEL, 0.05, 0.05, slow, cmd, h)
    assert late is not None and late > 2.0


def test_allowance_ideal_delay_by_hand_and_by_brute_force() -> None:
    # a bias of 5 mN m on a wheel at 100 rad/s: an ideal detector that
    # knows friction only to +-50 % gains (5e-3 - 0.5 tau_f) per second
    t = np.round(np.arange(0.0, 30.0, 0.1), 10)
    speed = np.full_like(t, 100.0)
    cmd = np.zeros_like(t)
    h = 6.37
    tau_f = 4e-6 * 100 + math.tanh(100 / 0.05) * (2e-3 + 1e-3 * math.exp(-((100 / 5) ** 2)))
    bias = FaultSpec(1, "bias", 10.0, 20.0, 5e-3)
    got = ideal_delay(t, bias, WHEEL, 0.05, 0.05, speed, cmd, h, friction_error=0.5)
    m = math.ceil(h * FLOOR / ((5e-3 - 0.5 * tau_f) * 0.1))
    assert got == pytest.approx(m * 0.1, abs=1e-9)
    # later than the ideal that knows the friction; never for a bias the
    # allowance covers
    assert got > ideal_delay(t, bias, WHEEL, 0.05, 0.05, speed, cmd, h)
    small = FaultSpec(1, "bias", 10.0, None, 0.9 * 0.5 * tau_f)
    assert ideal_delay(t, small, WHEEL, 0.05, 0.05, speed, cmd, h, friction_error=0.5) is None
    # a viscous fault from a wheel's stop: it rests 4 s (the hold
    # allowance) before it turns the other way, against every window
    # [a, b] searched one by one
    slow = np.interp(t, [0.0, 8.0, 12.0, 30.0], [30.0, 0.0, 0.0, -60.0])
    visc = FaultSpec(1, "viscous", 7.0, None, 6e-4)
    got = ideal_delay(t, visc, WHEEL, 0.05, 0.05, slow, cmd, h, friction_error=0.5)
    inside = np.flatnonzero(t >= 7.0 - 1e-9)
    w = slow[inside]
    f = -6e-4 * w * 0.1  # the fault's extra friction torque, per sample
    fr = 4e-6 * w + np.tanh(w / 0.05) * (2e-3 + 1e-3 * np.exp(-((w / 5) ** 2)))
    allow = np.where(np.abs(w) < 0.16, np.maximum(0.5 * np.abs(fr), 1.5 * 3e-3), 0.5 * np.abs(fr))
    allow = allow * 0.1
    first = next(
        b
        for b in range(1, len(inside))
        if any(abs(f[a:b].sum()) - allow[a:b].sum() >= h * FLOOR for a in range(b))
    )
    assert got == pytest.approx(t[inside[first]] - 7.0, abs=1e-9)
    exact = ideal_delay(t, visc, WHEEL, 0.05, 0.05, slow, cmd, h)
    assert 5.0 < got and exact < got


def test_fault_scores_are_the_scores_one_at_a_time() -> None:
    # the campaign's shared evaluation gives the same floats as the three
    # functions, bit for bit, at rest, moving and crossing zero, and for a
    # fault outside the samples
    t = np.round(np.arange(0.0, 40.0, 0.1), 10)
    speed = np.interp(t, [0.0, 15.0, 25.0, 40.0], [0.0, 0.01, -6.0, 30.0])
    cmd = 2e-3 * np.sin(t / 3.0)
    for fault in (
        FaultSpec(1, "dead", 5.0, 30.0),
        FaultSpec(1, "coulomb", 12.0, None, 0.02),
        FaultSpec(1, "bias", 20.0, 22.0, -4e-3),
        FaultSpec(1, "viscous", 50.0, 60.0, 4e-4),
    ):
        args = (t, fault, WHEEL, 0.05, 0.05, speed, cmd, 0.5)
        for dt in (None, 0.1):
            expected = (
                observability(*args, dt=dt),
                observability(*args, stiction=False, dt=dt),
                ideal_delay(*args[:7], 6.37, dt=dt),
                ideal_delay(*args[:7], 6.37, dt=dt, friction_error=0.5),
            )
            assert fault_scores(*args, 6.37, dt=dt) == expected


def test_rest_share_by_hand() -> None:
    t = np.arange(0.0, 10.0, 1.0)
    speed = np.array([0.0, 0.01, 0.1, 0.2, 5.0, 0.05, 0.0, 0.0, 0.0, 0.0])
    cmd = np.array([0.0, 1e-3, 4e-3, 1e-3, 1e-3, 5e-3, 1e-3, 0.0, 0.0, 0.0])
    # fault on [1, 7): at rest with |u| < 1.5 x 3e-3 on t = 1, 2, 6
    assert rest_share(t, FaultSpec(1, "dead", 1.0, 7.0), WHEEL, speed, cmd, 0.5) == 0.5


def test_clear_delay_by_hand() -> None:
    t = np.arange(0.0, 10.0, 1.0)
    x = np.array([0, 1, 1, 1, 1, 1, 0, 0, 0, 0], dtype=bool)
    assert clear_delay(t, x, FaultSpec(1, "dead", 1.0, 4.0)) == (True, 2.0)
    assert clear_delay(t, x, FaultSpec(1, "dead", 1.0, 7.0)) == (False, None)
    assert clear_delay(t, x, FaultSpec(1, "dead", 1.0, None)) == (False, None)
    held = np.array([0, 1, 1, 1, 1, 1, 1, 1, 1, 1], dtype=bool)
    assert clear_delay(t, held, FaultSpec(1, "dead", 1.0, 4.0)) == (True, None)


def test_episode_counts_by_hand() -> None:
    t = np.arange(0.0, 10.0, 1.0)
    flags = np.array([0, 0, 1, 1, 0, 1, 1, 0, 0, 1], dtype=bool)
    # fault on [1, 8): first flag at 2, clear at 4, re-flag at 5, clear at 7
    assert episode_counts(t, flags, FaultSpec(1, "dead", 1.0, 8.0)) == (2, 1)
    # persistent: the clear at 7 and the re-flag at 9 count too
    assert episode_counts(t, flags, FaultSpec(1, "dead", 1.0, None)) == (2, 2)
    assert episode_counts(t, np.zeros(10, dtype=bool), FaultSpec(1, "dead", 1.0, None)) == (0, 0)


def _quiet_gain_fault() -> tuple[memmae.SimRun, dict]:
    # 30 % torque from 2 s, a slew then a hold: the fault shows, then not
    sc = Scenario(
        "quiet", Maneuver.target(60.0, 40.0, 80.0), (FaultSpec(1, "gain", 2.0, None, 0.3),), 90.0
    )
    run = memmae.simulate(sc, seed=2)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    return run, r


def test_a_fault_that_goes_quiet_is_held_with_its_reason() -> None:
    run, r = _quiet_gain_fault()
    state = r["state"][:, 0]
    first = int(np.flatnonzero(state == 1)[0])
    assert run.t[first] < 4.0
    assert (state[first:] > 0).all(), "cleared while the fault is active"
    assert state[-1] == 2
    held = [e for e in r["events"] if e[2] == "held"]
    assert held and all(e[1] == 1 and "K" in e[3].split("|") for e in held)
    assert not [e for e in r["events"] if e[2] == "cleared"]
    assert (r["threshold"][:, 0] > 5).all()


def test_a_held_wheel_clears_once_the_diagnosed_cause_is_ruled_out() -> None:
    # a bias on a pointing wheel, 20-45 s: step 2 names it, and after its
    # end step 1 rules the bias out within a few seconds; step 1's own fits
    # also keep K plausible, which the quiet command after the end cannot
    # rule out, so without clear_on_decision the wheel stays held (with or
    # without the residual's shortfall test)
    cfg = SpacecraftConfig.reference()
    fault = FaultSpec(1, "bias", 20.0, 45.0, 0.01)
    run = memmae.simulate(
        Scenario("bias", Maneuver("target"), (fault,), duration=70.0), cfg, seed=3
    )
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    on = memmae.Memmae(cfg).run(*args)
    off = memmae.Memmae(cfg, clear_on_decision=0).run(*args)
    off_predicted = memmae.Memmae(cfg, clear_on_decision=0, rule_out_on_residual=0).run(*args)
    np.testing.assert_array_equal(off["state"], off_predicted["state"])

    def wheel_1(out: dict, kind: str) -> list[tuple[float, str | None]]:
        return [(e[0], e[3]) for e in out["events"] if e[1] == 1 and e[2] == kind]

    before = run.t < 45.0
    np.testing.assert_array_equal(on["flagged"][before], off["flagged"][before])
    (final,) = wheel_1(on, "final")
    assert final[1] == "bias"
    (cleared,) = wheel_1(on, "cleared")
    assert 45.0 < cleared[0] <= 48.0 and cleared[1] == "bias"
    assert not on["flagged"][-1, 0]
    assert wheel_1(off, "cleared") == [] and off["flagged"][-1, 0]
    assert [c for _, c in wheel_1(off, "held")][-1] == "K|bias"


def test_the_residual_falling_short_of_the_fault_rules_the_cause_out_sooner() -> None:
    # a small bias (0.0035 N m) on RW1 of a sinusoidal maneuver, 20-40 s:
    # its predicted fault alone, less twice the allowance, takes over 3 s
    # to clear the bound after the end (3.6 s); the residual's shortfall
    # from the smallest fault the fit allows, less one allowance, 2.8 s.
    # The same fault left on is never cleared. (At 0.002 N m the fit's
    # lower bound is too close to no fault for either test to rule the
    # bias out.)
    cfg = SpacecraftConfig.reference()

    def run(end: float | None, seed: int, residual: int) -> tuple[memmae.SimRun, dict]:
        fault = FaultSpec(1, "bias", 20.0, end, 0.0035)
        sim = memmae.simulate(
            Scenario("bias", Maneuver("sinusoidal"), (fault,), duration=60.0), cfg, seed=seed
        )
        est = memmae.Memmae(cfg, rule_out_on_residual=residual)
        return sim, est.run(sim.t, sim.gyro, sim.wheel_speed, sim.cmd)

    def cleared(out: dict) -> list[float]:
        return [e[0] for e in out["events"] if e[1] == 1 and e[2] == "cleared"]

    sim, on = run(40.0, 3, 1)
    _, off = run(40.0, 3, 0)
    before = sim.t < 40.0
    np.testing.assert_array_equal(on["flagged"][before], off["flagged"][before])
    (t_on,) = cleared(on)
    (t_off,) = cleared(off)
    assert 40.0 < t_on <= 43.0 < t_off
    for seed in (3, 7):
        sim, out = run(None, seed, 1)
        state = out["state"][:, 0]
        first = int(np.flatnonzero(state == 1)[0])
        assert sim.t[first] < 25.0
        assert (state[first:] > 0).all(), f"seed {seed}: cleared while the fault is active"
        assert cleared(out) == []


def test_status_csv_says_held(tmp_path: Path) -> None:
    sc = Scenario(
        "quiet", Maneuver.target(60.0, 40.0, 80.0), (FaultSpec(1, "gain", 2.0, None, 0.3),), 90.0
    )
    run = memmae.simulate(sc, seed=2)
    run.write(tmp_path / "sim")
    out = tmp_path / "diag"
    assert (
        main(
            [
                "diagnose",
                str(tmp_path / "sim/telemetry.csv"),
                "--config",
                str(tmp_path / "sim/spacecraft.toml"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    status = pd.read_csv(out / "status.csv")
    assert status["rw1_state"].iloc[-1] == "held"
    assert set(status["rw2_state"]) == {"healthy"}
    assert (status["rw1_threshold"] > 0).all()


def test_false_alarm_rate_sets_the_threshold_and_bad_values_name_the_key(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    cfg = SpacecraftConfig.reference()
    z = [0.0, 0.0, 0.0]
    loose = memmae.Memmae(cfg, false_alarm_rate=10.0).step(0.0, z, z, z)
    strict = memmae.Memmae(cfg, false_alarm_rate=1e-8).step(0.0, z, z, z)
    assert loose.threshold[0] < strict.threshold[0]
    for key, bad in (
        ("false_alarm_rate", 0.0),
        ("friction_allowance", -1.0),
        ("torque_allowance", -1e-3),
        ("clear_margin", -1.0),
        ("plausible_ratio", 1.5),
        ("drift", 0.0),
    ):
        with pytest.raises(memmae.ConfigError, match=key):
            memmae.Memmae(cfg, **{key: bad})
    with pytest.raises(memmae.ConfigError, match="friction_allowance"):
        memmae.Memmae(SpacecraftConfig(detector={"friction_allowance": -0.5}))
    cfg.save(tmp_path / "sc.toml")
    (tmp_path / "t.csv").write_text(
        "t,wx,wy,wz,rw1_speed,rw2_speed,rw3_speed,rw1_cmd,rw2_cmd,rw3_cmd\n"
        "0,0,0,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0,0,0\n"
    )
    args = [
        "diagnose",
        str(tmp_path / "t.csv"),
        "--config",
        str(tmp_path / "sc.toml"),
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args + ["--false-alarm-rate", "-1"]) == 2
    assert "--false-alarm-rate" in capsys.readouterr().err
    assert main(args + ["--false-alarm-rate", "1e-3"]) == 0
    assert main(args + ["--method", "emmae", "--false-alarm-rate", "1e-3"]) == 2
    assert "not an option of --method emmae" in capsys.readouterr().err


def test_friction_drifting_within_the_allowance_raises_no_alarm() -> None:
    # RW1's Coulomb friction climbs by 45 % of the model's over 5 minutes
    # (a thermal transient; inside the stated +-50 %) and then stays: the
    # friction calibration must track it without calling it a fault, and
    # the nominal test alone must not either
    cfg = SpacecraftConfig.reference()
    c0 = cfg.wheels[0].coulomb
    steps, start, span = 60, 600.0, 300.0
    faults = tuple(
        FaultSpec(
            1,
            "coulomb",
            start + span * k / steps,
            start + span * (k + 1) / steps if k < steps - 1 else None,
            c0 * (1.0 + 0.45 * (k + 1) / steps),
        )
        for k in range(steps)
    )
    scenario = Scenario("drift", Maneuver(), faults, duration=start + span + 600.0)
    for seed in (1, 2):
        run = memmae.simulate(scenario, cfg, seed=seed)
        args = (run.t, run.gyro, run.wheel_speed, run.cmd)
        for memory in (None, 0.0):
            opts = {} if memory is None else {"calibration_memory": memory}
            out = memmae.Memmae(cfg, detect_only=1, **opts).run(*args, flags_only=True)
            assert not out["flagged"].any(), f"seed {seed}, calibration_memory {memory}"


def test_roc_counts_count_as_detection_metrics_does() -> None:
    # random flags over windowed, simultaneous and persistent faults: the
    # sweep's vectorized counts equal the per-setting metrics
    t = np.arange(0.0, 60.0, 0.1)
    faults = [
        FaultSpec(1, "dead", 10.0, 20.0),
        FaultSpec(2, "bias", 10.0, 20.0, 0.01),
        FaultSpec(1, "dead", 35.0, 41.0),
        FaultSpec(3, "viscous", 50.0, None, 1e-3),
    ]
    faulty = np.zeros((len(t), 3), dtype=bool)
    for f in faults:
        faulty[(t >= f.onset) & (t < (np.inf if f.end is None else f.end)), f.wheel - 1] = True
    rng = np.random.default_rng(5)
    flags = (
        rng.random((8, len(t), 3))
        < np.array([0.0, 0.002, 0.01, 0.05, 0.2, 0.5, 0.9, 1.0])[:, None, None]
    )
    counts = roc_counts(t, flags, faulty, faults)
    for k in range(len(flags)):
        m = detection_metrics(t, flags[k], faulty, faults)
        detected = sum(v is not None for e in m["events"] for v in e["flagged_at"].values())
        assert counts[k] == (detected, m["false_alarms"])
    assert counts[0] == (0, 0) and counts[-1] == (4, 3)
    assert len({c for c in counts}) > 4  # the settings differ
