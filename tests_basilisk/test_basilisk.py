"""memmae inside Basilisk (run in .venv-basilisk by `make basilisk`, part of
`make test`): the module runs in a Basilisk simulation, reads and writes
its messages, and decides what `memmae diagnose` decides on the telemetry
the same run logged; the fault injector acts on Basilisk's wheels; the
configuration derived from the Basilisk objects is memmae's spacecraft."""

from __future__ import annotations

import memmae
import numpy as np
import pytest
from Basilisk.architecture import messaging
from memmae.basilisk import build, spacecraft_config
from memmae.scenarios import FaultSpec, Maneuver


@pytest.fixture(scope="module")
def dead_flight():
    flight = build(
        "reference",
        Maneuver.target(40.0, -60.0, 80.0),
        [FaultSpec(1, "dead", 20.0, 40.0)],
        60.0,
        fdir=True,
    )
    task = "task"
    flight.parts["avail"] = flight.memmae.rwAvailOutMsg.recorder()
    flight.parts["rw1"] = flight.rw_effector.rwOutMsgs[0].recorder()
    flight.sim.AddModelToTask(task, flight.parts["avail"])
    flight.sim.AddModelToTask(task, flight.parts["rw1"])
    return flight.run()


def test_the_module_decides_what_diagnose_decides_on_the_logged_telemetry(dead_flight):
    module = dead_flight.memmae
    assert len(module.reports) == 601
    flagged = [e for e in module.events if e[2] == "flagged"]
    assert [e[1] for e in flagged] == [1] and 20.0 < flagged[0][0] < 21.0
    decided = [e for e in module.events if e[2] == "diagnosed" and e[1] == 1]
    dead = [e for e in decided if e[3] == "K"]
    assert dead and dead[0][0] < 22.0 and abs(dead[0][5]) < 0.1 * 0.2  # K ratio below 0.1
    offline = memmae.diagnose(module.telemetry_frame(), dead_flight.config)
    # bit for bit: the same times, probabilities and estimates
    assert offline.events == module.events


def test_the_module_writes_basilisks_availability_and_the_mapping_honours_it(dead_flight):
    avail = np.array(dead_flight.parts["avail"].wheelAvailability)[:, :3]
    t = np.array(dead_flight.parts["avail"].times()) * 1e-9
    off = t[avail[:, 0] == messaging.UNAVAILABLE]
    # unavailable from the dead decision; available again only once the data
    # prove it healthy (with the mapping commanding it nothing, they cannot:
    # it stays held)
    assert len(off) and 20.0 < off[0] < 22.0
    cleared = [e[0] for e in dead_flight.memmae.events if e[1] == 1 and e[2] == "cleared"]
    last = avail[-1, 0]
    assert last == (messaging.AVAILABLE if cleared else messaging.UNAVAILABLE)
    assert (avail[:, 1:] == messaging.AVAILABLE).all()
    # with RW1 unavailable, Basilisk's torque mapping commands it nothing
    cmd = np.array([r["t"] for r in dead_flight.memmae.reports])
    frame = dead_flight.memmae.telemetry_frame()
    during = (frame.t > off[0] + 0.15) & (frame.t < off[-1])
    assert during.sum() > 50 and (frame.rw1_cmd[during] == 0.0).all()
    assert len(cmd) == len(frame)


def test_the_injected_dead_wheel_delivers_no_torque_in_its_window(dead_flight):
    rec = dead_flight.parts["rw1"]
    t = np.array(rec.times()) * 1e-9
    u = np.array(rec.u_current)
    inside = (t > 20.05) & (t < 39.95)
    before = (t > 5.0) & (t < 19.95)
    assert (u[inside] == 0.0).all() and np.abs(u[before]).max() > 1e-3


def test_the_configuration_derived_from_basilisk_is_memmaes_spacecraft(dead_flight):
    ref = memmae.SpacecraftConfig.reference()
    cfg = dead_flight.config
    np.testing.assert_allclose(np.array(cfg.inertia), np.array(ref.inertia), atol=1e-12)
    for a, b in zip(cfg.wheels, ref.wheels, strict=True):
        np.testing.assert_allclose(a.axis, b.axis, atol=1e-15)
        assert a.inertia == b.inertia and a.viscous == b.viscous and a.coulomb == b.coulomb
        assert a.max_torque == pytest.approx(b.max_torque, rel=1e-15)
        assert a.max_speed == pytest.approx(b.max_speed, rel=1e-12)
    again = spacecraft_config(
        np.array(dead_flight.parts["spacecraft"].hub.IHubPntBc_B),
        list(dead_flight.parts["factory"].rwList.values()),
    )
    assert again.wheels == cfg.wheels


def test_memmaes_sinusoid_is_flown_and_a_pyramid_bias_is_found():
    from memmae import _core

    sinusoid = Maneuver()  # memmae's sinusoidal maneuver, flown by Guidance
    flight = build(
        "pyramid4", sinusoid, [FaultSpec(3, "bias", 30.0, None, 0.03)], 50.0, seed=1
    ).run()
    truth = flight.truth_frame()
    assert flight.config.wheel_count == 4 and len(truth) == 501
    # the attitude follows the reference while healthy (a few degrees)
    for t in (10.0, 20.0):
        row = truth[np.isclose(truth.t, t)]
        q = row[["q1", "q2", "q3", "q4"]].to_numpy()
        e = [a * np.sin(2 * np.pi * t / p) for a, p in zip((20, 15, 25), (30, 40, 50), strict=True)]
        assert _core.angle_between_deg(q, _core.quat_from_euler_deg(*e))[0] < 8.0
    events = flight.memmae.events
    flags = [(e[0], e[1]) for e in events if e[2] == "flagged"]
    assert flags and flags[0][1] == 3 and 30.0 < flags[0][0] < 32.0
    assert all(w == 3 for _, w in flags)  # no false alarm on the healthy wheels
    assert truth.rw3_faulty.iloc[-1] == 1 and truth.rw3_faulty.iloc[0] == 0


def test_simulate_engine_basilisk_writes_what_the_builtin_engine_writes(tmp_path):
    import pandas as pd
    from memmae.cli import main

    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'duration = 30.0\nspacecraft = "pyramid4"\n'
        '[[maneuvers]]\nkind = "sinusoidal"\n'
        '[[faults]]\nkind = "coulomb"\nwheel = 2\nmagnitude = 0.02\nonset = 10.0\n'
    )
    for engine in ("builtin", "basilisk"):
        argv = ["simulate", "--scenario", str(scenario), "--engine", engine]
        assert main([*argv, "--out", str(tmp_path / engine)]) == 0
    for name in ("telemetry.csv", "truth.csv"):
        ours = pd.read_csv(tmp_path / "builtin" / name)
        theirs = pd.read_csv(tmp_path / "basilisk" / name)
        # the same rows and columns
        assert len(ours) == len(theirs) == 301
        assert list(ours.columns) == list(theirs.columns)
        np.testing.assert_array_equal(ours.t, theirs.t)
    # with FDIR both write each wheel's recovery action in truth.csv
    for engine in ("builtin", "basilisk"):
        argv = ["simulate", "--scenario", str(scenario), "--engine", engine, "--fdir", "on"]
        assert main([*argv, "--out", str(tmp_path / f"{engine}-fdir")]) == 0
    ours = pd.read_csv(tmp_path / "builtin-fdir" / "truth.csv")
    theirs = pd.read_csv(tmp_path / "basilisk-fdir" / "truth.csv")
    assert list(ours.columns) == list(theirs.columns) and "rw2_action" in theirs.columns
    assert set(theirs.rw2_action) <= {"nominal", "excluded"}
    cfg = memmae.SpacecraftConfig.load(tmp_path / "basilisk" / "spacecraft.toml")
    assert cfg.wheel_count == 4
    d = memmae.diagnose(tmp_path / "basilisk" / "telemetry.csv", cfg)
    flags = [e for e in d.events if e[2] == "flagged"]
    assert flags and flags[0][1] == 2 and 10.0 < flags[0][0] < 12.0
