"""FDD metrics of the metrics docs, computed from flag arrays and the truth.

- Detection delay: first time at or after a fault's onset (and before its
  end) at which the wheel is flagged, minus the onset; an event's delay is the
  largest over its wheels, ``None`` if a wheel was missed.
- False alarm: a flag episode (rising edge) on a healthy wheel outside the
  2 s window after a fault on that wheel ended. Counted in episodes, and as a
  rate per hour of healthy wheel time.
- Isolation accuracy: fraction of samples, outside 3 s after each
  transition of the true faulty set, where the flagged set equals it.
- Observability of a fault: the largest, over sub-windows of the fault, of
  the integrated torque the fault takes from (or adds to) the wheel, less
  the integrated worst-case friction-model error, in units of the noise
  floor of the integrated wheel-speed measurement ``sqrt(2) Js sigma_W``.
  Observable >= 10, marginal 3 to 10, unobservable < 3. At rest the
  allowance is friction's hold (see ``observability``).
- Persistence: a clear of a wheel while its fault is still active is a
  clear-while-active; a later flag within the same fault a re-flag.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from . import _core
from .scenarios import FaultSpec

__all__ = [
    "CLEAR_WINDOW_S",
    "OBSERVABLE",
    "MARGINAL",
    "FaultEvent",
    "FaultScores",
    "PAIRS",
    "cause_correct",
    "clear_delay",
    "detection_metrics",
    "episode_counts",
    "fault_events",
    "fault_scores",
    "fault_torque",
    "final_diagnosis",
    "ideal_delay",
    "last_decision",
    "latest_size",
    "observability",
    "observability_class",
    "rest_share",
    "roc_counts",
    "sample_interval",
    "separable",
    "size_error",
]

#: Observability scores at or above this are "observable" (the metrics docs).
OBSERVABLE = 10.0
#: Scores from this up to OBSERVABLE are "marginal", below "unobservable".
MARGINAL = 3.0

#: the metrics docs: flags within this time after a fault on the wheel ended are not false alarms.
CLEAR_GRACE_S = 2.0
#: A fault that ends should be cleared within this time when the wheel is
#: excited (the metrics docs: Clearing).
CLEAR_WINDOW_S = 3.0
#: the metrics docs: samples within this time after a transition are left out of isolation accuracy.
TRANSITION_GUARD_S = 3.0


@dataclass(frozen=True)
class FaultEvent:
    """Faults sharing onset and end: one event of the scenario (wheels 1-based)."""

    wheels: tuple[int, ...]
    onset: float
    end: float | None


def fault_events(faults: Sequence[FaultSpec]) -> list[FaultEvent]:
    """Groups a fault schedule into events, in onset order."""
    groups: dict[tuple[float, float | None], list[int]] = {}
    for f in faults:
        groups.setdefault((f.onset, f.end), []).append(f.wheel)
    return [
        FaultEvent(tuple(sorted(set(w))), onset, end)
        for (onset, end), w in sorted(groups.items(), key=lambda kv: kv[0][0])
    ]


def last_decision(
    events: Sequence[tuple], wheel: int, start: float, stop: float
) -> tuple[tuple, float] | None:
    """The last confident cause decided for ``wheel`` in ``[start, stop)``
    (a MEMMAE ``diagnosed`` event, "none" left out) and the time that cause
    was first decided there; ``None`` if no cause was decided."""
    causes = [
        e
        for e in events
        if e[1] == wheel
        and e[2] == "diagnosed"
        and start <= e[0] < stop
        and e[3] not in (None, "none")
    ]
    if not causes:
        return None
    last = causes[-1]
    return last, next(e[0] for e in causes if e[3] == last[3])


def latest_size(
    result: dict[str, Any],
    wheel: int,
    decided: str,
    start: float,
    stop: float,
) -> tuple[float, float] | None:
    """The size of the decided cause set ``decided`` (``"K|bias"``) for
    ``wheel`` (1-based) at the last sample in ``[start, stop)`` on which
    MEMMAE's status showed that decision while the fault clearly showed
    (step-1 statistic ``SHOWS_CLEARLY`` noise floors above its threshold):
    the filter's latest estimate and standard deviation, as the episode's
    final diagnosis carries them (the first nominal samples after a fault
    can still read just above the threshold). ``None`` where no such sample
    exists. ``result`` is a ``run()`` result."""
    from .estimators import CAUSE_LETTERS

    code = sum(1 << CAUSE_LETTERS.index(c) for c in decided.split("|"))
    t = np.asarray(result["t"])
    i = wheel - 1
    floor_above = np.asarray(result["statistic"])[:, i] - np.asarray(result["threshold"])[:, i]
    clearly = floor_above >= SHOWS_CLEARLY
    ok = (
        (t >= start - 1e-9)
        & (t < stop - 1e-9)
        & (np.asarray(result["decision"])[:, i] == code)
        & clearly
    )
    hit = np.flatnonzero(ok)
    if not len(hit):
        return None
    k = hit[-1]
    return float(result["estimate"][k, i]), float(result["estimate_std"][k, i])


def final_diagnosis(
    result: dict[str, Any], wheel: int, start: float, stop: float, active_end: float
) -> tuple[tuple, float, float, float] | None:
    """An episode's diagnosis as the campaign, ``reproduce`` and the
    Basilisk validation score it: the last confident cause decided for
    ``wheel`` in ``[start, stop)`` (:func:`last_decision`), the time it was
    first decided, and its size and standard deviation from
    :func:`latest_size` up to ``active_end`` (the fault's end), or the
    decision event's own where the result has no per-sample status.
    ``None`` if no cause was decided."""
    found = last_decision(result["events"], wheel, start, stop)
    if found is None:
        return None
    event, decided_at = found
    estimate, std = event[5], event[6]
    if "decision" in result:
        latest = latest_size(result, wheel, event[3], start, min(stop, active_end))
        if latest is not None:
            estimate, std = latest
    return event, decided_at, estimate, std


def _window(t: np.ndarray, fault: FaultSpec) -> np.ndarray:
    """The samples of ``t`` inside ``[onset, end)`` of ``fault``."""
    end = np.inf if fault.end is None else fault.end
    return (t >= fault.onset - 1e-9) & (t < end - 1e-9)


def sample_interval(t: np.ndarray) -> float:
    """The median sample interval of ``t``, s (0 for fewer than two samples)."""
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def _impulses(
    t: np.ndarray,
    inside: np.ndarray,
    fault: FaultSpec,
    wheel: Any,
    sign_eps: float,
    speed: np.ndarray,
    cmd: np.ndarray,
    dt: float | None = None,
) -> tuple[float, np.ndarray, np.ndarray]:
    """On the fault's samples ``inside``: the sample interval (``dt``, or
    :func:`sample_interval` of ``t``), the true speed, and the fault's
    impulse per sample (N m s)."""
    dt = sample_interval(t) if dt is None else dt
    w = np.asarray(speed, dtype=float)[inside]
    f = fault_torque(fault, wheel, sign_eps, w, np.asarray(cmd, dtype=float)[inside]) * dt
    return dt, w, f


def _noise_floor(wheel: Any, speed_noise: float) -> float:
    """The noise floor ``sqrt(2) Js sigma_W`` of the integrated residual, N m s."""
    return math.sqrt(2.0) * wheel.inertia * speed_noise


def fault_torque(
    fault: FaultSpec, wheel: Any, sign_eps: float, speed: np.ndarray, cmd: np.ndarray
) -> np.ndarray:
    """The true rotor torque of the faulty wheel minus the nominal wheel's on
    the same trajectory, per sample (N m). ``wheel`` is its ``WheelConfig``,
    ``speed`` its true speed and ``cmd`` its torque command per sample."""
    k = wheel.motor_constant
    u = np.clip(cmd / k, -wheel.max_current, wheel.max_current) * k
    sign = np.tanh(speed / sign_eps)
    if fault.kind == "dead":
        return -u
    if fault.kind == "gain":
        return -(1.0 - fault.magnitude) * u
    if fault.kind == "viscous":
        return -(fault.magnitude - wheel.viscous) * speed
    if fault.kind == "coulomb":
        return -(fault.magnitude - wheel.coulomb) * sign
    return np.full_like(speed, fault.magnitude)  # bias


def friction(wheel: Any, sign_eps: float, speed: np.ndarray) -> np.ndarray:
    """Nominal friction torque of paper eq. 5, N m."""
    x = speed / wheel.stribeck_speed
    return wheel.viscous * speed + np.tanh(speed / sign_eps) * (
        wheel.coulomb + wheel.stribeck * np.exp(-x * x)
    )


#: Noise floors above the step-1 threshold at which a flagged wheel's fault
#: clearly shows (the core's constant): the size an episode ends with is
#: read on such samples.
SHOWS_CLEARLY: float = _core.SHOWS_CLEARLY

#: A wheel counts as resting below this true speed, rad/s (three tachometer
#: sigmas plus the smooth-sign width at the default sensors).
REST_SPEED = 0.16


def observability(
    t: np.ndarray,
    fault: FaultSpec,
    wheel: Any,
    sign_eps: float,
    speed_noise: float,
    speed: np.ndarray,
    cmd: np.ndarray,
    friction_error: float,
    stiction: bool = True,
    *,
    dt: float | None = None,
) -> float:
    """The observability score of ``fault`` (the metrics docs) from the truth: the
    largest ``|int_a^b f dt| - int_a^b m dt`` over windows inside the fault,
    over ``sqrt(2) Js sigma_W``. ``speed`` and ``cmd`` are the faulty wheel's
    true speed and command.

    The allowance is ``m = friction_error * |tau_f(W)|`` while the wheel
    moves. While it rests (true speed below ``REST_SPEED``) the nominal
    wheel's friction is not a function of the speed but a holding torque
    anywhere up to its breakaway, so ``m = (1 + friction_error)(c + d)``
    there: a fault that only changes how hard friction holds a resting
    wheel (a dead or weak motor, more Coulomb friction, under a command
    friction could hold) counts as unobservable, as the metrics docs' own
    example of a dead wheel under a command near zero says. ``stiction=False``
    gives the score without that (the allowance of the moving wheel
    everywhere), reported beside it as ``observability_literal``.
    ``dt``: :func:`sample_interval` of ``t``, if already known."""
    found = _fault_samples(t, fault, wheel, sign_eps, speed, cmd, friction_error, dt)
    if found is None:
        return 0.0
    _, _, dt, w, f, m = found
    return _score(wheel, f, _allowance(wheel, w, m, dt, friction_error, stiction), speed_noise)


def _fault_samples(
    t: np.ndarray,
    fault: FaultSpec,
    wheel: Any,
    sign_eps: float,
    speed: np.ndarray,
    cmd: np.ndarray,
    friction_error: float,
    dt: float | None,
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray] | None:
    """The times ``t`` as floats, the fault's samples, the sample interval,
    their true speeds, the fault's impulses and the moving wheel's
    allowance ``friction_error |tau_f|`` (N m) there; ``None`` if the fault
    has no sample."""
    t = np.asarray(t, dtype=float)
    inside = _window(t, fault)
    if not inside.any():
        return None
    dt, w, f = _impulses(t, inside, fault, wheel, sign_eps, speed, cmd, dt)
    return t, inside, dt, w, f, friction_error * np.abs(friction(wheel, sign_eps, w))


def _allowance(
    wheel: Any, w: np.ndarray, m: np.ndarray, dt: float, friction_error: float, stiction: bool
) -> np.ndarray:
    """The allowance per sample (N m s) of the score: the moving wheel's
    ``m`` (N m), and with ``stiction`` the holding torque up to breakaway
    where the wheel rests (see :func:`observability`)."""
    if stiction:
        hold = (1.0 + friction_error) * (wheel.coulomb + wheel.stribeck)
        m = np.where(np.abs(w) < REST_SPEED, np.maximum(m, hold), m)
    return m * dt


def _gains(step: np.ndarray) -> np.ndarray:
    """``max`` over ``a <= b`` of ``S_b - S_a`` for each ``b``, ``S`` the
    running sum of ``step`` from 0 (its first entry, for ``b = 0``, is 0)."""
    s = np.concatenate(([0.0], np.cumsum(step)))
    return s - np.minimum.accumulate(s)


def _score(wheel: Any, f: np.ndarray, allowed: np.ndarray, speed_noise: float) -> float:
    """:func:`observability` from the fault's impulses ``f`` and the
    allowance per sample ``allowed`` (N m s, :func:`_allowance`)."""
    best = 0.0
    for sign in (1.0, -1.0):
        best = max(best, float(np.max(_gains(sign * f - allowed))))
    return best / _noise_floor(wheel, speed_noise)


class FaultScores(NamedTuple):
    """What the campaign reports of a fault from the truth
    (:func:`fault_scores`)."""

    #: :func:`observability`.
    observability: float
    #: :func:`observability` with ``stiction=False``.
    observability_literal: float
    #: :func:`ideal_delay` (friction known exactly), s; ``None`` if never.
    ideal_delay: float | None
    #: :func:`ideal_delay` with the friction error allowed, s; ``None`` if never.
    allowance_ideal_delay: float | None


def fault_scores(
    t: np.ndarray,
    fault: FaultSpec,
    wheel: Any,
    sign_eps: float,
    speed_noise: float,
    speed: np.ndarray,
    cmd: np.ndarray,
    friction_error: float,
    threshold: float,
    *,
    dt: float | None = None,
) -> FaultScores:
    """:func:`observability` with and without ``stiction`` and
    :func:`ideal_delay` at ``threshold`` without and with the allowance of
    ``friction_error``, the same numbers, from one evaluation of the
    fault's torque and friction (what the campaign reports of every
    fault)."""
    found = _fault_samples(t, fault, wheel, sign_eps, speed, cmd, friction_error, dt)
    if found is None:
        return FaultScores(0.0, 0.0, None, None)
    t, inside, dt, w, f, m = found
    allowed = _allowance(wheel, w, m, dt, friction_error, True)
    literal = _allowance(wheel, w, m, dt, friction_error, False)
    return FaultScores(
        _score(wheel, f, allowed, speed_noise),
        _score(wheel, f, literal, speed_noise),
        _ideal(t, inside, f, None, fault, wheel, speed_noise, threshold),
        _ideal(t, inside, f, allowed, fault, wheel, speed_noise, threshold),
    )


def ideal_delay(
    t: np.ndarray,
    fault: FaultSpec,
    wheel: Any,
    sign_eps: float,
    speed_noise: float,
    speed: np.ndarray,
    cmd: np.ndarray,
    threshold: float,
    *,
    dt: float | None = None,
    friction_error: float | None = None,
) -> float | None:
    """The delay of an ideal step 1: a detector that knew the wheel's
    friction exactly (no allowance), saw no noise and flagged when the
    fault's integrated torque since its onset, ``max_a |int_a^t f dt|``
    with ``a >= onset``, reaches ``threshold`` noise floors (the metrics
    docs). Measured like the campaign's delays (the first sample at or
    after onset where it holds, minus the onset); ``None`` if never inside
    the fault. No real detector at that threshold flags much earlier: only
    noise that happens to point the fault's way can make one earlier.

    With ``friction_error`` the ideal detector knows the friction only to
    that fraction, as the real one does: it flags when
    ``max_a (|int_a^t f dt| - int_a^t m dt)`` reaches the threshold, ``m``
    the allowance of :func:`observability` (the *allowance ideal delay*;
    a detector that must not take friction error for a fault flags no
    earlier, unless it learns the wheel's friction).
    ``dt``: :func:`sample_interval` of ``t``, if already known."""
    t = np.asarray(t, dtype=float)
    fe = 0.0 if friction_error is None else friction_error
    found = _fault_samples(t, fault, wheel, sign_eps, speed, cmd, fe, dt)
    if found is None:
        return None
    t, inside, dt, w, f, m = found
    allowed = None if friction_error is None else _allowance(wheel, w, m, dt, fe, True)
    return _ideal(t, inside, f, allowed, fault, wheel, speed_noise, threshold)


def _ideal(
    t: np.ndarray,
    inside: np.ndarray,
    f: np.ndarray,
    allowed: np.ndarray | None,
    fault: FaultSpec,
    wheel: Any,
    speed_noise: float,
    threshold: float,
) -> float | None:
    """:func:`ideal_delay` from the fault's samples ``inside``, their
    impulses ``f`` and the allowance per sample (N m s; ``None``: none)."""
    floor = _noise_floor(wheel, speed_noise)
    times = t[inside]
    # the fault acts over the sample interval ending at the next sample, so
    # the m-th interval's impulse is first seen at the sample times[m]
    first = None
    for sign in (1.0, -1.0):
        step = sign * f[:-1] if allowed is None else sign * f[:-1] - allowed[:-1]
        hit = np.flatnonzero(_gains(step)[1:] >= threshold * floor)
        if len(hit) and (first is None or hit[0] + 1 < first):
            first = int(hit[0]) + 1
    return None if first is None else float(times[first] - fault.onset)


def rest_share(
    t: np.ndarray,
    fault: FaultSpec,
    wheel: Any,
    speed: np.ndarray,
    cmd: np.ndarray,
    friction_error: float,
) -> float:
    """Fraction of the fault's samples on which the wheel rests (true speed
    below ``REST_SPEED``) under a command that friction within the allowed
    error could hold (``|u| < (1 + friction_error)(c + d)``). There a fault
    changes the wheel's speed by less than the tachometer noise, whatever
    its observability score says (the score's allowance vanishes at rest)."""
    t = np.asarray(t, dtype=float)
    inside = _window(t, fault)
    if not inside.any():
        return 0.0
    hold = (1.0 + friction_error) * (wheel.coulomb + wheel.stribeck)
    w = np.abs(np.asarray(speed, dtype=float)[inside])
    u = np.abs(np.asarray(cmd, dtype=float)[inside])
    return float(np.mean((w < REST_SPEED) & (u < hold)))


def observability_class(score: float) -> str:
    """``observable``, ``marginal`` or ``unobservable`` (the metrics docs)."""
    if score >= OBSERVABLE:
        return "observable"
    return "marginal" if score >= MARGINAL else "unobservable"


def episode_counts(t: np.ndarray, flagged: np.ndarray, fault: FaultSpec) -> tuple[int, int]:
    """``(clears_while_active, reflags)`` of one wheel's flags over a fault:
    falling edges before the fault ends, after it was first flagged, and
    rising edges after such a clear."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(flagged, dtype=bool)
    inside = _window(t, fault)
    seq = x[inside]
    if not seq.any():
        return 0, 0
    seq = seq[int(np.argmax(seq)) :]
    clears = int(np.sum(seq[:-1] & ~seq[1:]))
    reflags = int(np.sum(~seq[:-1] & seq[1:]))
    return clears, reflags


def clear_delay(t: np.ndarray, flagged: np.ndarray, fault: FaultSpec) -> tuple[bool, float | None]:
    """Whether ``fault``'s wheel was flagged at the fault's end, and the time
    from the end to the flag dropping (``None`` if it did not drop before
    the run ended, or was not flagged; ``(False, None)`` for a persistent
    fault)."""
    if fault.end is None:
        return False, None
    t = np.asarray(t, dtype=float)
    x = np.asarray(flagged, dtype=bool)
    k = int(np.searchsorted(t, fault.end - 1e-9))
    if k == 0 or k > len(t) or not x[k - 1]:
        return False, None
    off = np.flatnonzero(~x[k:])
    return True, (float(t[k + off[0]] - fault.end) if len(off) else None)


#: the metrics docs: the cause pairs the data may leave unseparated, keyed as decided sets.
PAIRS = ("K|bias", "c|bias", "b|c", "b|bias")


def separable(
    t: np.ndarray, fault: FaultSpec, wheel: Any, speed: np.ndarray, cmd: np.ndarray
) -> dict[str, bool]:
    """Which cause pairs the truth over the fault separates (the metrics docs): ``K``
    from bias when the delivered command's range exceeds 10 % of the torque
    limit; ``c`` from bias when the speed changes sign; ``b`` from ``c``
    and from bias when the speed's range exceeds 20 % of its mean |W|."""
    t = np.asarray(t, dtype=float)
    inside = _window(t, fault)
    w = np.asarray(speed, dtype=float)[inside]
    k = wheel.motor_constant
    u = np.clip(np.asarray(cmd, dtype=float)[inside] / k, -wheel.max_current, wheel.max_current) * k
    if not len(w):
        return dict.fromkeys(PAIRS, False)
    u_range = float(u.max() - u.min())
    sign_change = bool(w.min() < 0.0 < w.max())
    spread = float(w.max() - w.min()) > 0.2 * float(np.mean(np.abs(w)))
    return {
        "K|bias": u_range > 0.1 * wheel.max_torque,
        "c|bias": sign_change,
        "b|c": spread,
        "b|bias": spread,
    }


def cause_correct(decided: str | None, true: str, pairs: dict[str, bool]) -> bool:
    """the metrics docs: right when the decided set is the true cause, or a pair that
    holds it while the truth could not separate the pair."""
    if decided is None:
        return False
    if decided == true:
        return True
    parts = decided.split("|")
    return len(parts) == 2 and true in parts and not pairs.get(decided, True)


def size_error(
    fault: FaultSpec,
    wheel: Any,
    estimate: float | None,
    std: float | None,
    friction_error: float,
) -> tuple[float | None, bool | None]:
    """the metrics docs size error of a decided cause and whether the truth lies
    within two stated standard deviations: the absolute error of the K
    ratio for dead and gain; the relative error for ``b``, ``c`` and bias,
    only when the parameter's change is at least five times the
    friction-model error drawn for the wheel (``None`` otherwise)."""
    if estimate is None:
        return None, None
    if fault.kind in ("dead", "gain"):
        truth = 0.0 if fault.kind == "dead" else fault.magnitude
        err = abs(estimate / wheel.motor_constant - truth)
        inside = std is not None and err <= 2.0 * std / wheel.motor_constant
        return err, inside
    nominal = {"viscous": wheel.viscous, "coulomb": wheel.coulomb, "bias": 0.0}[fault.kind]
    scale = wheel.coulomb + wheel.stribeck if fault.kind == "bias" else nominal
    if abs(fault.magnitude - nominal) < 5.0 * abs(friction_error) * scale:
        return None, None
    err = abs(estimate - fault.magnitude)
    inside = std is not None and err <= 2.0 * std
    return err / abs(fault.magnitude), inside


def _rising(flagged: np.ndarray) -> np.ndarray:
    """Where a flag rises, along the rows (axis -2) of ``(..., n, N)`` flags."""
    before = np.zeros_like(flagged)
    before[..., 1:, :] = flagged[..., :-1, :]
    return flagged & ~before


def _healthy(t: np.ndarray, faulty: np.ndarray, faults: Sequence[FaultSpec]) -> np.ndarray:
    """``(n, N)``: where a wheel is healthy, outside its faults and the
    :data:`CLEAR_GRACE_S` after each fault's end (where a flag still up is
    not a false alarm)."""
    grace = faulty.copy()
    for f in faults:
        if f.end is not None:
            grace[:, f.wheel - 1] |= (t >= f.end) & (t < f.end + CLEAR_GRACE_S)
    return ~grace


def _event_window(t: np.ndarray, ev: FaultEvent) -> np.ndarray:
    """The samples of fault event ``ev``: from its onset to its end (or the run's)."""
    end = (float(t[-1]) if len(t) else 0.0) + 1e-9 if ev.end is None else ev.end
    return (t >= ev.onset - 1e-9) & (t < end)


def roc_counts(
    t: np.ndarray,
    flagged: np.ndarray,
    faulty: np.ndarray,
    faults: Sequence[FaultSpec],
) -> list[tuple[int, int]]:
    """For each setting of a detection sweep (``flagged`` of shape
    ``(settings, n, N)``): the faulty wheels flagged within their fault's
    window and the false alarms, counted as :func:`detection_metrics`
    counts them (its ``flagged_at`` entries that are not ``None``, its
    ``false_alarms``)."""
    t = np.asarray(t, dtype=float)
    flagged = np.asarray(flagged, dtype=bool)
    healthy = _healthy(t, np.asarray(faulty, dtype=bool), faults)
    false_alarms = (_rising(flagged) & healthy).sum(axis=(1, 2))
    detected = np.zeros(len(flagged), dtype=int)
    for ev in fault_events(faults):
        window = _event_window(t, ev)
        for w in ev.wheels:
            detected += flagged[:, window, w - 1].any(axis=1)
    return [(int(d), int(f)) for d, f in zip(detected, false_alarms, strict=True)]


def detection_metrics(
    t: np.ndarray,
    flagged: np.ndarray,
    faulty: np.ndarray,
    faults: Sequence[FaultSpec],
    *,
    dt: float | None = None,
) -> dict[str, Any]:
    """Events, false alarms and isolation accuracy of one method on one run.

    ``flagged`` and ``faulty`` are (n, N) boolean arrays (rows are samples);
    ``dt``: :func:`sample_interval` of ``t``, if already known.
    """
    t = np.asarray(t, dtype=float)
    flagged = np.asarray(flagged, dtype=bool)
    faulty = np.asarray(faulty, dtype=bool)
    n_wheels = flagged.shape[1]
    events = []
    for ev in fault_events(faults):
        window = _event_window(t, ev)
        flagged_at: dict[str, float | None] = {}
        for w in ev.wheels:
            hit = np.flatnonzero(window & flagged[:, w - 1])
            flagged_at[str(w)] = float(t[hit[0]]) if len(hit) else None
        delays = [None if v is None else v - ev.onset for v in flagged_at.values()]
        target = np.zeros(n_wheels, dtype=bool)
        target[[w - 1 for w in ev.wheels]] = True
        isolated = (
            bool(np.any(np.all(flagged[window] == target, axis=1))) if window.any() else False
        )
        cleared_at = None
        if ev.end is not None:
            after = np.flatnonzero((t >= ev.end) & ~flagged[:, target].any(axis=1))
            cleared_at = float(t[after[0]]) if len(after) else None
        events.append(
            {
                "wheels": list(ev.wheels),
                "onset": ev.onset,
                "end": ev.end,
                "flagged_at": flagged_at,
                "delay": None if any(d is None for d in delays) else round(max(delays), 10),
                "isolated": isolated,
                "cleared_at": cleared_at,
            }
        )
    # false alarms: rising edges on a healthy wheel outside the grace window
    healthy = _healthy(t, faulty, faults)
    false_alarms = int((_rising(flagged) & healthy).sum())
    healthy_samples = int(healthy.sum())
    dt = sample_interval(t) if dt is None else dt
    healthy_hours = healthy_samples * dt / 3600.0
    # isolation accuracy
    changes = np.flatnonzero(np.any(faulty[1:] != faulty[:-1], axis=1)) + 1
    keep = np.ones(len(t), dtype=bool)
    for k in changes:
        keep &= ~((t >= t[k]) & (t < t[k] + TRANSITION_GUARD_S))
    match = np.all(flagged == faulty, axis=1)
    iso = float(match[keep].mean()) if keep.any() else math.nan
    delays = [e["delay"] for e in events]
    return {
        "events": events,
        "false_alarms": false_alarms,
        "false_alarms_per_hour": false_alarms / healthy_hours if healthy_hours > 0 else 0.0,
        "max_delay": None
        if not delays or any(d is None for d in delays)
        else max(d for d in delays if d is not None),
        "missed": sum(d is None for d in delays),
        "healthy_hours": healthy_hours,
        "isolation_accuracy": iso,
        "max_simultaneous": int(flagged.sum(axis=1).max()) if len(t) else 0,
    }
