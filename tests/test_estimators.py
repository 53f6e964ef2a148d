"""Estimators from Python: streaming == batch, construction, errors, dropouts."""

from __future__ import annotations

import math

import memmae
import numpy as np
import pytest
from memmae import Emmae, InputError, Memmae, SpacecraftConfig, get_scenario


@pytest.fixture(scope="module")
def comparison() -> memmae.SimRun:
    return memmae.simulate(get_scenario("comparison"), seed=4)


def test_memmae_step_and_run_agree(comparison: memmae.SimRun) -> None:
    r = comparison
    a, b = Memmae(r.spacecraft), Memmae(r.spacecraft)
    steps = [a.step(r.t[k], r.gyro[k], r.wheel_speed[k], r.cmd[k]) for k in range(len(r.t))]
    batch = b.run(r.t, r.gyro, r.wheel_speed, r.cmd)
    assert np.array_equal(batch["flagged"], np.array([s.flagged for s in steps]))
    assert batch["statistic"].tobytes() == np.array([s.statistic for s in steps]).tobytes()
    streamed_events = [(s.t, *e) for s in steps for e in s.events]
    assert streamed_events == batch["events"]
    # the run finds both simultaneous faults and decides cause K (dead motor)
    flagged_during = batch["flagged"][(r.t >= 46) & (r.t < 55)]
    assert flagged_during[:, 1].any() and flagged_during[:, 2].any()
    diagnosed = [e for e in batch["events"] if e[2] == "diagnosed"]
    assert {e[1] for e in diagnosed if e[3] == "K"} == {1, 2, 3}


def test_emmae_step_and_run_agree_and_isolate_one_wheel(comparison: memmae.SimRun) -> None:
    r = comparison
    a, b = Emmae(r.spacecraft), Emmae(r.spacecraft)
    steps = [a.step(r.t[k], r.gyro[k], r.wheel_speed[k], r.cmd[k]) for k in range(len(r.t))]
    batch = b.run(r.t, r.gyro, r.wheel_speed, r.cmd)
    batch_p = batch["hypothesis_probabilities"]
    assert batch_p.tobytes() == np.array([s.hypothesis_probabilities for s in steps]).tobytes()
    # one result shape for every method: the same keys as MEMMAE's run
    assert set(batch) == set(
        Memmae(r.spacecraft).run(r.t[:2], r.gyro[:2], r.wheel_speed[:2], r.cmd[:2])
    )
    assert [(s.t, *e) for s in steps for e in s.events] == batch["events"]
    assert a.hypotheses == ["none", "RW1", "RW2", "RW3"]
    assert all(len(s.faulty_wheels) <= 1 for s in steps)
    full = Emmae(r.spacecraft, full=True)
    assert len(full.hypotheses) == 13 and full.hypotheses[1] == "RW1:K"
    s = full.step(0.0, r.gyro[0], r.wheel_speed[0], r.cmd[0])
    p = s.hypothesis_probabilities
    assert len(p) == 13 and math.isclose(sum(p), 1.0)


def test_result_objects_have_dicts() -> None:
    m = Memmae(SpacecraftConfig.reference())
    s = m.step(0.0, [0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0])
    d = s.to_dict()
    assert d["flagged"] == [False, False, False] and d["mode"] == 0
    assert d["fused_state"] == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]


def test_bad_arguments_name_the_argument() -> None:
    m = Memmae(SpacecraftConfig.reference())
    with pytest.raises(InputError, match="wheel_speeds"):
        m.step(0.0, [0, 0, 0], [0, 0], [0, 0, 0])
    with pytest.raises(InputError, match="gyro"):
        m.step(0.0, "abc", [0, 0, 0], [0, 0, 0])
    with pytest.raises(InputError, match="wheel_cmds"):
        m.step(0.0, [0, 0, 0], [0, 0, 0], [0, np.nan, 0])
    m.step(1.0, [0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(InputError, match="time must increase"):
        m.step(1.0, [0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(memmae.ConfigError, match="false_alarm_rate"):
        Memmae(SpacecraftConfig.reference(), false_alarm_rate=-2.0)
    with pytest.raises(memmae.ConfigError, match="friction_allowance"):
        Memmae(SpacecraftConfig.reference(), friction_allowance=-0.1)
    with pytest.raises(memmae.ConfigError, match="forgetting_factor"):
        Memmae(SpacecraftConfig.reference(), forgetting_factor=1.5)
    with pytest.raises(InputError, match="spacecraft"):
        Memmae("reference")
    b = Memmae(SpacecraftConfig.reference())
    t = np.array([0.0, 0.1, 0.1])
    with pytest.raises(InputError, match=r"row 3 \(t = 0.1 s\)"):
        b.run(t, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match="gyro"):
        b.run(t, np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)))


def test_nan_samples_are_skipped_and_counted(comparison: memmae.SimRun) -> None:
    r = comparison
    speeds = r.wheel_speed.copy()
    speeds[10:140:13, 0] = np.nan  # dropouts before the first fault
    m = Memmae(r.spacecraft)
    out = m.run(r.t[:140], r.gyro[:140], speeds[:140], r.cmd[:140])
    assert m.skipped == len(range(10, 140, 13))
    assert not out["flagged"].any()
    assert out["skipped"].sum() == m.skipped


def test_pyramid_and_config_noise() -> None:
    cfg = SpacecraftConfig.pyramid4()
    run = memmae.simulate(get_scenario("detection"), cfg, duration=40)
    out = Memmae(cfg).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    assert out["flagged"].shape == (len(run.t), 4)
    window = (run.t >= 16.5) & (run.t < 30)
    assert out["flagged"][window, 0].all()
    assert not out["flagged"][run.t < 15, :].any()


def test_rls_recovers_parameters() -> None:
    r = memmae.Rls([0.0, 0.0], forgetting_factor=1.0, delta=1e-9)
    for k in range(50):
        x = [math.sin(0.3 * k), 1.0]
        r.step(x, 0.5 * x[0] - 0.25)
    assert r.theta == pytest.approx([0.5, -0.25], abs=1e-9)
    with pytest.raises(InputError, match="theta0"):
        memmae.Rls([0.0] * 5)


def test_toml_tables_tune_the_estimators(tmp_path) -> None:
    text = (
        "[detector]\nfalse_alarm_rate = 1e-8\nconfirm_samples = 3\n"
        "[diagnoser]\nprobability_floor = 1e-3\n"
    )
    cfg = SpacecraftConfig.from_toml(text)
    assert cfg.detector == {"false_alarm_rate": 1e-8, "confirm_samples": 3}
    p = tmp_path / "sc.toml"
    cfg.save(p)
    assert SpacecraftConfig.load(p) == cfg
    run = memmae.simulate(get_scenario("comparison"), duration=20)
    strict = memmae.make_estimator(cfg).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    default = Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    # the tables apply however the estimator is built
    direct = Memmae(cfg).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    assert direct["statistic"].tobytes() == strict["statistic"].tobytes()
    first = lambda r: run.t[np.flatnonzero(r["flagged"][:, 0])[0]]  # noqa: E731
    # a higher threshold and three confirmations instead of one: later
    assert first(strict) >= first(default) + 0.2 - 1e-9
    assert (strict["threshold"] > default["threshold"]).all()
    assert len(memmae.make_estimator(cfg, "emmae-full").hypotheses) == 13
    with pytest.raises(memmae.ConfigError, match="detector.speed"):
        SpacecraftConfig.from_toml("[detector]\nspeed = 3\n")
    with pytest.raises(memmae.ConfigError, match="method"):
        memmae.make_estimator(cfg, "kalman")


@pytest.mark.parametrize("method", ["memmae", "emmae", "emmae-full"])
def test_extreme_inputs_raise_memmae_errors_never_panics(method: str) -> None:
    # wild measurements are rejected by the screen and counted; whatever
    # happens is a result with finite outputs or a memmae error, never a panic
    rng = np.random.default_rng(0)
    cfg = SpacecraftConfig.reference()
    errors: list[str] = []
    rejected = 0
    for _ in range(40):
        est = memmae.make_estimator(cfg, method)
        for k in range(20):
            scale = 10.0 ** rng.uniform(-3, 300)
            args = [rng.normal(size=3) * scale for _ in range(3)]
            try:
                step = est.step(0.1 * (k + 1), *args)
            except memmae.MemmaeError as e:  # a PanicException would not be caught here
                errors.append(type(e).__name__)
                break
            assert np.isfinite(step.fused_state).all() or step.skipped
            assert all(np.isfinite(x) for x in step.statistic if x is not None)
        rejected += est.screen_counts["rejected_samples"]
    assert set(errors) <= {"NumericalError", "InputError"}
    assert rejected > 400


def test_cause_table_stubs_and_python_constants_agree() -> None:
    from pathlib import Path

    from memmae import _core, estimators, scenarios
    from memmae.campaign import CAUSE_OF_KIND

    letters = [c["letter"] for c in _core.CAUSES]
    assert letters == ["K", "b", "c", "bias"]
    assert list(estimators.CAUSE_LETTERS) == letters
    assert set(CAUSE_OF_KIND.values()) == set(letters)
    assert set(CAUSE_OF_KIND) == set(scenarios.FAULT_KINDS)
    assert estimators.CAUSE_UNITS["K"] == "N m/A"
    # the stub documents the tables and the per-wheel probability layout
    stub = (Path(memmae.__file__).parent / "_core.pyi").read_text()
    for name in ("OPTIONS", "CAUSES", "FAULT_KINDS"):
        assert f"{name}:" in stub
    layout = ", ".join(letters)
    assert f"no fault, {layout}" in stub
    # the run arrays and the step dicts follow the table
    cfg = SpacecraftConfig.reference()
    run = memmae.simulate(get_scenario("comparison"), cfg, seed=2, duration=20)
    r = Memmae(cfg).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    assert r["probabilities"].shape[2] == len(letters) + 1
    m = Memmae(cfg)
    for k in range(len(run.t)):
        s = m.step(run.t[k], run.gyro[k], run.wheel_speed[k], run.cmd[k])
        for p in s.probabilities.values():
            assert list(p) == ["none", *letters]
    # decision codes: one bit per cause, "no fault" the next bit
    codes = set(np.unique(r["decision"]))
    assert codes <= {-1, 0, 1 << len(letters)} | set(range(1, 1 << len(letters)))
    # the options table is the only source of defaults and of TOML keys
    keys = {o["key"] for o in _core.OPTIONS}
    assert estimators.DETECTOR_KEYS | estimators.DIAGNOSER_KEYS <= keys
    assert {o["table"] for o in _core.OPTIONS} == {"detector", "diagnoser", "sensors"}


def test_validation_is_the_cores_and_names_the_key() -> None:
    # a noise-free simulation is valid; the estimators need a noise model
    cfg = SpacecraftConfig(sensors=memmae.SensorConfig(gyro_noise=0.0))
    assert memmae.simulate(get_scenario("nofault"), cfg, duration=1).gyro.shape[1] == 3
    with pytest.raises(memmae.ConfigError, match=r"sensors\.gyro_noise: must be positive"):
        Memmae(cfg)
    with pytest.raises(memmae.ConfigError, match=r"sensors\.dt"):
        memmae.SensorConfig(dt=-1.0) and SpacecraftConfig(sensors=memmae.SensorConfig(dt=-1.0))
    # options go through the core's table: whole numbers, known keys
    for bad in (2.5, -1, 2**40):
        with pytest.raises(memmae.ConfigError, match="confirm_samples"):
            Memmae(SpacecraftConfig.reference(), confirm_samples=bad)
    with pytest.raises(memmae.ConfigError, match="detector.confirm_samples"):
        Memmae(SpacecraftConfig(detector={"confirm_samples": 2.5}))
    # the friction calibration: off, or a memory of at least ten windows
    with pytest.raises(
        memmae.ConfigError, match="calibration_memory: must be 0 .off. or at least 50 s"
    ):
        Memmae(SpacecraftConfig.reference(), calibration_memory=10.0)
    Memmae(SpacecraftConfig(detector={"calibration_memory": 0.0, "calibrated_allowance": 0.2}))
    with pytest.raises(memmae.ConfigError, match="substeps"):
        memmae.Emmae(SpacecraftConfig.reference(), substeps=0.5)
    with pytest.raises(memmae.ConfigError, match="not an option"):
        memmae.Emmae(SpacecraftConfig.reference(), false_alarm_rate=1e-3)
    # the same failure gives the same class from step() and run()
    big = SpacecraftConfig.reference()
    run = memmae.simulate(get_scenario("comparison"), big, seed=0, duration=3)
    cmd = run.cmd.copy()
    cmd[5, 0] = np.inf
    m = Memmae(big)
    with pytest.raises(InputError) as streamed:
        for k in range(len(run.t)):
            m.step(run.t[k], run.gyro[k], run.wheel_speed[k], cmd[k])
    with pytest.raises(InputError) as batch:
        Memmae(big).run(run.t, run.gyro, run.wheel_speed, cmd)
    assert "row 6 (t = 0.5 s)" in str(batch.value) and str(streamed.value) in str(batch.value)


@pytest.mark.parametrize("method", ["memmae", "emmae"])
def test_flags_only_gives_the_same_flags(method: str) -> None:
    # the campaign's ROC collects only the flags: the same ones
    cfg = SpacecraftConfig.reference()
    run = memmae.simulate(get_scenario("detection"), cfg, seed=2, duration=60)
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    est = memmae.Memmae if method == "memmae" else memmae.Emmae
    full = est(cfg).run(*args)
    lean = est(cfg).run(*args, flags_only=True)
    assert sorted(lean) == ["flagged", "t"]
    assert np.array_equal(lean["t"], full["t"])
    assert np.array_equal(lean["flagged"], full["flagged"])
    assert full["flagged"].any()  # a fault was flagged: not a trivial match


def test_detection_sweep_gives_each_settings_flags() -> None:
    # the campaign's ROC: one pass over the data, the same flags as a
    # detect-only run at each setting, and settings that do differ
    cfg = SpacecraftConfig.reference()
    run = memmae.simulate(get_scenario("detection"), cfg, seed=2, duration=60)
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    rates = (10.0, 1e-4, 1e-12)
    sweep = memmae.estimators.detection_sweep(cfg, rates, *args)
    assert sweep.shape == (3, len(run.t), 3) and sweep.dtype == bool
    for k, rate in enumerate(rates):
        alone = Memmae(cfg, false_alarm_rate=rate, detect_only=1).run(*args, flags_only=True)
        assert np.array_equal(sweep[k], alone["flagged"])
    assert sweep[0].sum() > sweep[2].sum() > 0  # a lower threshold flags more


def test_detection_sweep_names_what_is_wrong() -> None:
    cfg = SpacecraftConfig.reference()
    run = memmae.simulate(get_scenario("detection"), cfg, seed=2, duration=2)
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    sweep = memmae.estimators.detection_sweep
    with pytest.raises(InputError, match="false_alarm_rates: expected at least one"):
        sweep(cfg, [], *args)
    with pytest.raises(InputError, match="false_alarm_rates: expected a sequence"):
        sweep(cfg, "fast", *args)
    with pytest.raises(memmae.ConfigError, match=r"false_alarm_rates\[1\]"):
        sweep(cfg, [1.0, -1.0], *args)
    with pytest.raises(memmae.ConfigError, match="detect_only: set by the sweep"):
        sweep(cfg, [1.0], *args, detect_only=0)
    with pytest.raises(InputError, match="wheel_speeds: expected shape"):
        sweep(cfg, [1.0], run.t, run.gyro, run.wheel_speed[:, :2], run.cmd)
    cmd = run.cmd.copy()
    cmd[5, 0] = np.inf
    with pytest.raises(InputError, match="row 6"):
        sweep(cfg, [1.0], run.t, run.gyro, run.wheel_speed, cmd)
