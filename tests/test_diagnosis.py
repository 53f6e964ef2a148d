"""Step 2 (issue: diagnosis): a dead wheel is not a bias, sizes carry a
standard deviation, and the size prior is a configuration value."""

from __future__ import annotations

import memmae
import numpy as np
import pytest
from memmae import SpacecraftConfig
from memmae.campaign.scenarios import generate
from memmae.estimators import CAUSE_LETTERS, make_estimator
from memmae.metrics import SHOWS_CLEARLY
from memmae.scenarios import get_scenario
from memmae.simulation import simulate


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_dead_wheel_under_a_saturated_command_is_k_not_bias(seed: int) -> None:
    # Table 3: RW2 dead from 75 to 90 s with its command at the torque
    # limit; K = 0 and bias = -u fit alike, but a 0.2 N m bias is far
    # outside its prior
    run = memmae.simulate(get_scenario("detection"), seed=seed)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    decided = [e for e in r["events"] if e[1] == 2 and e[2] == "diagnosed" and 75 <= e[0] < 92]
    assert decided, "no decision"
    assert all(e[3] != "bias" for e in decided), decided
    last = decided[-1]
    assert last[3] == "K" and abs(last[5] / 0.04) < 0.1 and last[6] > 0


def test_the_size_prior_weighs_the_decision() -> None:
    # the same run with a K prior so narrow that a dead motor is
    # implausible: the wheel is then decided bias while the fault lasts, so
    # the prior is applied (with the default one it is K throughout)
    run = memmae.simulate(get_scenario("detection"), seed=1)
    narrow = memmae.Memmae(SpacecraftConfig.reference(), size_prior_K=0.05)
    r = narrow.run(run.t, run.gyro, run.wheel_speed, run.cmd)
    decided = [e for e in r["events"] if e[1] == 2 and e[2] == "diagnosed" and 75 <= e[0] < 90]
    assert decided[-1][3] == "bias"
    with pytest.raises(memmae.ConfigError, match="size_prior_b"):
        memmae.Memmae(SpacecraftConfig.reference(), size_prior_b=0.0)


def test_probabilities_stay_normalized_with_the_size_prior() -> None:
    run = memmae.simulate(get_scenario("comparison"), seed=0)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    p = r["probabilities"]
    banked = ~np.isnan(p[..., 0])
    assert banked.any()
    np.testing.assert_allclose(p[banked].sum(axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("name", ["detection", "comparison"])
def test_fused_body_rate_stays_within_three_gyro_sigmas_under_dead_wheels(name: str) -> None:
    # eq. 18: the banks' fused state; the truth is the simulator's
    run = memmae.simulate(get_scenario(name), seed=4)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    during = run.faulty.any(axis=1)
    err = r["fused_state"][during, :3] - run.w_true[during]
    rms = np.sqrt((err**2).mean(axis=0))
    assert (rms < 3 * 1e-5).all(), rms
    assert r["fused_state"].shape == (len(run.t), 6)


def test_a_size_carries_the_friction_error_the_configuration_allows() -> None:
    # Table 4's viscous fault: the reported standard deviation covers the
    # filter's own and the +-50 % friction-model error projected on b; with
    # no allowance only the filter's remains. The truth (4e-4) lies within
    # two stated sigmas of each b decision.
    run = memmae.simulate(get_scenario("diagnosis"), seed=0)
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    honest = memmae.Memmae(SpacecraftConfig.reference()).run(*args)
    bare = memmae.Memmae(SpacecraftConfig.reference(), friction_allowance=0.0).run(*args)
    decided = [e for e in honest["events"] if e[2] == "diagnosed" and e[3] == "b"]
    assert decided
    for t, _, _, _, _, est, std in decided:
        k = int(np.searchsorted(run.t, t - 1e-9))
        assert std > bare["estimate_std"][k, 0] > 0
        assert abs(est - 4e-4) <= 2 * std
    # at rest (the end of the run) b cannot move the torque: a wide sigma
    assert honest["estimate_std"][-1, 0] > 10 * honest["estimate_std"][k, 0]


def test_each_episode_ends_with_one_final_diagnosis() -> None:
    # Table 3: four episodes on five wheel-faults, each cleared with its
    # final diagnosis: the last confident decision of the episode
    run = memmae.simulate(get_scenario("detection"), seed=0)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    ev = r["events"]
    cleared = [e for e in ev if e[2] == "cleared"]
    finals = [e for e in ev if e[2] == "final"]
    assert len(cleared) == len(finals) == 6
    for f in finals:
        assert f[3] == "K" and abs(f[5] / 0.04) < 0.1 and f[6] > 0
        last = [
            e
            for e in ev
            if e[1] == f[1] and e[2] == "diagnosed" and e[0] <= f[0] and e[3] != "none"
        ][-1]
        # the same cause, sized by the filter's latest estimate while the
        # fault showed: never less certain than when it was first decided,
        # and the truth (K = 0) within two stated sigmas
        assert last[3] == f[3]
        assert f[6] <= last[6] and abs(f[5]) <= max(abs(last[5]), 2 * f[6])


def test_the_final_size_is_the_latest_while_the_fault_shows() -> None:
    # RW1 dead from 15 s: decided K at once on a young filter; the final
    # carries the estimate the filter reached by the time the fault ended,
    # equal to the status's at the last sample that showed the fault
    run = memmae.simulate(get_scenario("detection"), seed=0)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    ev = [e for e in r["events"] if e[1] == 1 and e[0] < 31]
    first = next(e for e in ev if e[2] == "diagnosed" and e[3] == "K")
    final = next(e for e in ev if e[2] == "final")
    assert final[6] < 0.5 * first[6]
    assert abs(final[5]) < abs(first[5]) and abs(final[5]) <= 2 * final[6]
    from memmae.metrics import SHOWS_CLEARLY

    above = r["statistic"][:, 0] - r["threshold"][:, 0]
    shows = (above >= SHOWS_CLEARLY) & (run.t < final[0])
    k = np.flatnonzero(shows & (r["decision"][:, 0] == 1))[-1]
    assert (r["estimate"][k, 0], r["estimate_std"][k, 0]) == (final[5], final[6])
    from memmae.metrics import latest_size

    assert latest_size(r, 1, "K", 15.0, final[0]) == (final[5], final[6])
    assert latest_size(r, 1, "bias", 15.0, 30.0) is None


def test_a_fault_that_goes_away_before_the_clear_keeps_its_cause_as_final() -> None:
    # a Coulomb rise on RW2 for 60 s: once decided, c stands through the
    # fault and after it (the episode's evidence, and no cause decided on
    # data that no longer show the fault); the final is "c"
    from memmae.scenarios import FaultSpec, Maneuver, Scenario

    s = Scenario("coulomb", Maneuver(), (FaultSpec(2, "coulomb", 30.0, 90.0, 0.02),), 120.0)
    run = memmae.simulate(s, seed=8)
    r = memmae.Memmae(SpacecraftConfig.reference()).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    ev = [e for e in r["events"] if e[1] == 2]
    decided = [e[3] for e in ev if e[2] == "diagnosed"]
    finals = [e for e in ev if e[2] == "final"]
    assert "c" in decided and len(finals) == 1
    assert set(decided[decided.index("c") :]) <= {"c", "none"}
    assert finals[0][3] == "c" and abs(finals[0][5] - 0.02) < 0.2 * 0.02


def _coulomb_on_a_sinusoid(seed: int) -> tuple:
    # more Coulomb friction on RW4 of the pyramid while the maneuver swings
    # the command and the speed through both signs: while they share a
    # sign a weaker motor fits the data as well, so a short memory of the
    # evidence lets K and c take turns
    from memmae.scenarios import FaultSpec, Maneuver, Scenario

    s = Scenario(
        "coulomb_sinus",
        Maneuver(amplitude_deg=(5.3, 18.6, 13.7), period=(78.7, 20.9, 40.8)),
        (FaultSpec(4, "coulomb", 79.6, 104.1, 0.0116),),
        120.0,
    )
    cfg = SpacecraftConfig.preset("pyramid4")
    return memmae.simulate(s, cfg, seed=seed), cfg


@pytest.mark.parametrize("seed", [0, 3])
def test_the_episode_evidence_settles_what_alternating_phases_do_not(seed: int) -> None:
    run, cfg = _coulomb_on_a_sinusoid(seed)
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)

    def decisions(**kw: float) -> list[str]:
        r = memmae.Memmae(cfg, **kw).run(*args)
        return [e[3] for e in r["events"] if e[1] == 4 and e[2] in ("diagnosed", "final")]

    settled = decisions()  # 30 s of evidence
    assert settled[-1] == "c" and settled.count("c") == len(settled) - 1, settled
    # with 0.1 s of memory the decision follows the floored recursion's
    # turns: having decided c it turns away to a set and back (fewer turns
    # since a widening on data that do not clearly show the fault must
    # hold for a second)
    short = decisions(evidence_memory=0.1)
    first_c = short.index("c")
    assert len(short) > len(settled) and set(short[first_c:]) - {"c"}, short
    with pytest.raises(memmae.ConfigError, match="evidence_memory"):
        memmae.Memmae(cfg, evidence_memory=0.0)


@pytest.mark.parametrize("name", ["detection", "diagnosis", "coulomb"])
def test_a_cause_is_decided_only_on_data_that_show_the_fault(name: str) -> None:
    _check_decisions(name)


def test_a_cause_replaces_another_only_after_holding_a_second() -> None:
    # with 0.1 s of evidence the Coulomb case keeps changing its mind
    # (K|b|c to b|c|bias at 87.4 s on this seed); each
    # change to a set that neither narrows nor widens the standing one came
    # after the status had shown it for a second
    assert _check_decisions("coulomb", seed=2, evidence_memory=0.1) >= 1


def test_a_fault_that_has_ended_does_not_widen_its_cause() -> None:
    # RW3's second bias window of this generated run ends at 43.2 s; the
    # samples right after the end still read at the (capped) threshold while
    # the cause filters relax, and the bank briefly prefers `K|bias`. That
    # widening, on data that do not clearly show the fault, must hold for a
    # second first; it does not, so `bias` stands, is the episode's final
    # cause, and the wheel clears on it within 3 s
    spec = generate(7, 790)
    (_, second) = spec.scenario.faults
    assert (second.wheel, second.kind, round(second.end, 1)) == (3, "bias", 43.2)
    run = simulate(spec.scenario, spec.plant(), seed=spec.sim_seed)
    r = make_estimator(spec.model(), "memmae").run(run.t, run.gyro, run.wheel_speed, run.cmd)
    after = [e for e in r["events"] if e[1] == 3 and e[0] > second.onset]
    diagnosed = [e[3] for e in after if e[2] == "diagnosed"]
    assert diagnosed[-1] == "bias", diagnosed
    assert not [e for e in after if e[2] == "diagnosed" and e[0] > second.end], after
    (final,) = [e for e in after if e[2] == "final"]
    (cleared,) = [e for e in after if e[2] == "cleared"]
    assert final[3] == "bias" and second.end < cleared[0] <= second.end + 3.0


def _check_decisions(name: str, seed: int = 1, **options: float) -> int:
    # after a fault stops showing the cause filters relax toward the
    # nominal wheel; no new cause may come from that relaxation
    if name == "coulomb":
        run, cfg = _coulomb_on_a_sinusoid(seed)
    else:
        run, cfg = memmae.simulate(get_scenario(name), seed=2), SpacecraftConfig.reference()
    r = memmae.Memmae(cfg, **options).run(run.t, run.gyro, run.wheel_speed, run.cmd)
    events = [e for e in r["events"] if e[2] in ("diagnosed", "flagged")]
    assert any(e[2] == "diagnosed" and e[3] != "none" for e in events)
    standing: dict[int, set[str]] = {}
    replaced = 0
    for t, wheel, kind, cause, *_ in events:
        if kind == "flagged" or cause == "none":  # a new episode, or no cause stands
            standing[wheel] = set()
            continue
        k = int(np.searchsorted(run.t, t - 1e-9))
        shows = r["statistic"][k, wheel - 1] >= r["threshold"][k, wheel - 1]
        causes = set(cause.split("|"))
        old = standing.get(wheel, set())
        # on quiet data only a narrowing of the standing set
        assert shows or causes < old, (t, wheel, cause)
        clearly = r["statistic"][k, wheel - 1] >= r["threshold"][k, wheel - 1] + SHOWS_CLEARLY
        if old and (not (causes < old or causes > old) or (causes > old and not clearly)):
            # a replacement, or a widening on data that do not clearly show
            # the fault: the new set was the status's decision for the
            # second before it
            code = sum(1 << CAUSE_LETTERS.index(c) for c in causes)
            assert (r["decision"][k - 9 : k + 1, wheel - 1] == code).all(), (t, wheel, cause)
            replaced += 1
        standing[wheel] = causes
    return replaced
