"""Simulator from Python: streaming == batch, determinism, pyramid, errors."""

from __future__ import annotations

import memmae
import numpy as np
import pytest
from memmae import FaultSpec, InputError, Maneuver, Simulator, SpacecraftConfig, get_scenario


def _stream(sim: Simulator, n: int) -> dict[str, np.ndarray]:
    rows = [sim.step() for _ in range(n)]
    return {
        "t": np.array([r.t for r in rows]),
        "gyro": np.array([r.gyro for r in rows]),
        "attitude": np.array([r.attitude for r in rows]),
        "wheel_speed": np.array([r.wheel_speed for r in rows]),
        "cmd": np.array([r.cmd for r in rows]),
        "q_true": np.array([r.q_true for r in rows]),
        "w_true": np.array([r.w_true for r in rows]),
        "wheel_speed_true": np.array([r.wheel_speed_true for r in rows]),
        "faulty": np.array([r.faulty for r in rows]),
        "action": np.array([r.action for r in rows], dtype=np.int8),
        "reconfigured": np.array([r.reconfigured for r in rows]),
    }


@pytest.mark.parametrize("preset", ["reference", "pyramid4"])
def test_streaming_and_batch_give_the_same_bytes(preset: str) -> None:
    sc = get_scenario("comparison")
    cfg = SpacecraftConfig.preset(preset)
    a = Simulator(cfg, sc.maneuver, sc.faults, seed=11)
    b = Simulator(cfg, sc.maneuver, sc.faults, seed=11)
    streamed = _stream(a, 300)
    batch = b.run(300).arrays
    assert set(streamed) == set(batch)
    for k, v in batch.items():
        assert v.shape == streamed[k].shape, k
        assert v.tobytes() == streamed[k].tobytes(), k
    # and both continue identically afterwards
    assert a.step().gyro == b.step().gyro


def test_same_seed_same_bytes_and_seeds_differ() -> None:
    sc = get_scenario("detection")
    r1 = memmae.simulate(sc, seed=5, duration=20)
    r2 = memmae.simulate(sc, seed=5, duration=20)
    r3 = memmae.simulate(sc, seed=6, duration=20)
    assert r1.wheel_speed.tobytes() == r2.wheel_speed.tobytes()
    assert r1.gyro.tobytes() == r2.gyro.tobytes()
    assert r1.wheel_speed.tobytes() != r3.wheel_speed.tobytes()


def test_truth_marks_the_scheduled_faults() -> None:
    r = memmae.simulate(get_scenario("detection"))
    t, f = r.t, r.faulty
    assert len(t) == 1501 and t[-1] == pytest.approx(150.0)
    expected = np.zeros_like(f)
    for spec in get_scenario("detection").faults:
        expected[:, spec.wheel - 1] |= (t >= spec.onset) & (t < spec.end)
    np.testing.assert_array_equal(f, expected)


def test_dead_wheel_ignores_commands_and_slows_by_friction() -> None:
    # open loop: command full torque on RW2, which is dead from t = 0
    cfg = SpacecraftConfig.reference()
    sim = Simulator(cfg, Maneuver.target(0, 0, 0), [FaultSpec(2, "dead", 0.0)], disturbances=False)
    cmd = np.array([0.0, 0.2, 0.0])
    speeds = [sim.step(cmd).wheel_speed_true[1] for _ in range(50)]
    assert max(abs(s) for s in speeds) == 0.0  # starts at rest and never moves
    healthy = Simulator(cfg, Maneuver.target(0, 0, 0), disturbances=False)
    w = [healthy.step(cmd).wheel_speed_true[1] for _ in range(11)][-1]
    # 1 s of (0.2 - c - d) N m on Js = 0.01 kg m^2 with the body reaction: ~ 19.7 rad/s
    j_eff = 0.01 * (1 - 0.01 / 12.0)
    assert w == pytest.approx((0.2 - 2e-3) / j_eff, rel=0.03)


def test_bad_inputs_name_the_argument() -> None:
    sim = Simulator()
    with pytest.raises(InputError, match="cmd"):
        sim.step(np.zeros(4))
    with pytest.raises(InputError, match="cmd"):
        sim.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(InputError, match="wheel"):
        Simulator(faults=[FaultSpec(4, "dead", 1.0)])
    with pytest.raises(InputError, match="kind"):
        FaultSpec(1, "melted", 1.0)
    with pytest.raises(InputError, match="seed"):
        Simulator(seed=-1)
    with pytest.raises(memmae.ConfigError, match="magnitude"):
        Simulator(faults=[FaultSpec(1, "gain", 1.0, magnitude=2.0)])
    for bad in (0.03, 0.005):
        with pytest.raises(memmae.ConfigError, match="smooth_dt"):
            Simulator(smooth_dt=bad)


def test_smooth_samples_change_the_truth_only_far_below_the_noise() -> None:
    """The longer step on smooth samples, against 10 ms steps everywhere
    (``smooth_dt=plant_dt``): a spinning slew's true wheel speeds move by
    far less than the tachometer noise (0.05 rad/s), and the noise drawn is
    the same."""
    scenario = get_scenario("comparison")
    runs = [
        memmae.simulate(scenario, seed=4, duration=60.0),
        Simulator(
            SpacecraftConfig.resolve(scenario.spacecraft) if scenario.spacecraft else None,
            scenario.maneuvers,
            scenario.faults,
            seed=4,
            smooth_dt=0.01,
        ).run(601),
    ]
    a, b = (r.arrays for r in runs)
    moved = np.abs(a["wheel_speed_true"] - b["wheel_speed_true"]).max()
    assert 0.0 < moved < 1e-5
    noise = (a["wheel_speed"] - a["wheel_speed_true"]) - (b["wheel_speed"] - b["wheel_speed_true"])
    assert np.abs(noise).max() < 1e-12


def test_fdir_in_the_loop_takes_a_dead_wheel_out_and_says_when(tmp_path) -> None:
    import numpy as np
    from memmae.cli import main
    from memmae.scenarios import FaultSpec, Maneuver, Scenario

    sc = memmae.SpacecraftConfig.pyramid4()
    dead = Scenario(
        "pyramid_dead",
        Maneuver.target(60.0, 40.0, 80.0),
        (FaultSpec(1, "dead", 8.0, None, 0.0),),
        60.0,
    )
    off = memmae.simulate(dead, sc, seed=0)
    on = memmae.simulate(dead, sc, seed=0, fdir=True)
    assert off.reconfigurations() == [] and not off.arrays["action"].any()
    ((t, wheel, action),) = on.reconfigurations()
    assert wheel == 1 and action == "excluded" and 8.0 < t < 9.0
    # from the next sample on RW1 gets no command
    k = int(np.flatnonzero(on.arrays["reconfigured"])[0])
    assert (on.cmd[k + 1 :, 0] == 0.0).all() and (off.cmd[k + 1 :, 0] != 0.0).any()
    assert "rw1_action" in on.truth_frame().columns
    # a healthy run never reconfigures
    healthy = memmae.simulate(memmae.get_scenario("slew"), sc, seed=0, fdir=True)
    assert healthy.reconfigurations() == []
    # the CLI says when the allocation changed and why
    spec = tmp_path / "sc.toml"
    sc.save(spec)
    assert (
        main(
            [
                "simulate",
                "--scenario",
                "detection",
                "--spacecraft",
                str(spec),
                "--fdir",
                "on",
                "--duration",
                "30",
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 0
    )
    truth = __import__("pandas").read_csv(tmp_path / "o" / "truth.csv")
    assert "excluded" in set(truth["rw1_action"])


def test_a_wheel_out_on_three_wheels_comes_back_when_its_fault_ends() -> None:
    # on the triad an exclusion loses an axis; the excluded wheel keeps its
    # axis' command, so when the motor works again it is seen to respond,
    # cleared and restored, and the axis with it
    from memmae.fdir import pointing_error_deg
    from memmae.scenarios import FaultSpec, Maneuver, Scenario

    s = Scenario(
        "back", Maneuver.target(80.0, 5.0, -40.0), (FaultSpec(2, "dead", 12.0, 28.0),), 90.0
    )
    run = memmae.simulate(s, seed=4, fdir=True)
    moves = run.reconfigurations()
    assert [(w, a) for _, w, a in moves] == [(2, "excluded"), (2, "nominal")]
    assert 12.0 < moves[0][0] < 13.0 and 28.0 < moves[1][0] < 30.0
    assert pointing_error_deg(run, s.maneuver)[-1] < 0.5
