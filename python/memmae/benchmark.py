"""``memmae bench``: per-call and batch costs of the estimators from Python,
and the same EKF bank written in NumPy, FilterPy and numba, measured in the
same process on the same data.

Two numba versions: the **fair peer** (:mod:`memmae.fair_kernel`: the whole
run in one jitted function, preallocated, fixed sizes, structure used, the
same mathematics as the core; its probabilities are checked against
``memmae.Emmae`` in the same run, ``numba_fair_*_max_difference`` and
``numba_fair_*_best_equal``), and the **per-step** one below (called from
Python every sample, small arrays allocated, ``inv`` and BLAS products:
how a first numba port often looks, kept for reference and labelled so;
its ratio is not a claim).

The comparison bank is EMMAE's for the reference spacecraft: 4 filters with
state 7 (body rates, 3 wheel speeds, one augmented torque) and 6
measurements, the core's prediction (the linearized model's step where the
wheels' torques are linear over the sample, RK4 elsewhere),
`F = I + A dt + (A dt)^2 / 2`, Joseph update,
log-domain Bayesian weights with a floor, the same tuning as memmae's
``Emmae``. FilterPy and numba are optional (``pip install memmae[bench]``);
missing ones are reported as ``null``. Absolute times are for the machine
that ran them; the ratios, measured side by side, are the claim.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ._core import Emmae, Memmae
from .config import SpacecraftConfig
from .scenarios import get_scenario
from .simulation import simulate

__all__ = ["run_benchmarks"]

LN_2PI = math.log(2 * math.pi)


# -- the reference bank, written once; jit-able by numba --------------------


def _build_kernels(jit: Callable[[Any], Any]) -> Callable[..., float]:
    """EMMAE bank step for the reference triad. ``jit`` is identity (NumPy)
    or ``numba.njit``; the same source serves both."""

    @jit
    def torques(W, theta, u, hyp, K, imax, b, c, d, ws, eps):  # noqa: N803 - physics names
        s = np.tanh(W / eps)
        x = W / ws
        st = d * np.exp(-x * x)
        f = b * W + s * (c + st)
        df = b + (1.0 - s * s) / eps * (c + st) + s * st * (-2.0 * W / (ws * ws))
        m = K * np.minimum(np.maximum(u / K, -imax), imax)
        dth = np.zeros(3)
        if hyp >= 0:
            m[hyp] = theta
            dth[hyp] = 1.0
        return m - f, -df, dth

    @jit
    def cross(a, v):
        return np.array(
            [a[1] * v[2] - a[2] * v[1], a[2] * v[0] - a[0] * v[2], a[0] * v[1] - a[1] * v[0]]
        )

    @jit
    def skew(a):
        return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

    @jit
    def deriv(x, u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps):  # noqa: N803
        w = x[:3]
        W = x[3:6]  # noqa: N806
        tau, _, _ = torques(W, x[6], u, hyp, K, imax, b, c, d, ws, eps)
        H = J @ w + A @ (Js * W)  # noqa: N806
        dw = Jbi @ (-cross(w, H) - A @ tau)
        out = np.zeros(7)
        out[:3] = dw
        out[3:6] = tau / Js - A.T @ dw
        return out

    @jit
    def jacobian(x, u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps):  # noqa: N803
        w = x[:3]
        W = x[3:6]  # noqa: N806
        _, dsp, dth = torques(W, x[6], u, hyp, K, imax, b, c, d, ws, eps)
        H = J @ w + A @ (Js * W)  # noqa: N806
        wx = skew(w)
        dw_dw = Jbi @ (skew(H) - wx @ J)
        dw_dW = Jbi @ (-(wx @ A) * Js - A * dsp)  # noqa: N806
        dw_dth = -(Jbi @ (A @ dth))
        a = np.zeros((7, 7))
        a[:3, :3] = dw_dw
        a[:3, 3:6] = dw_dW
        a[:3, 6] = dw_dth
        a[3:6, :3] = -A.T @ dw_dw
        a[3:6, 3:6] = np.diag(dsp / Js) - A.T @ dw_dW
        a[3:6, 6] = dth / Js - A.T @ dw_dth
        return a

    @jit
    def propagate(x, u, dt, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps):  # noqa: N803
        ac = jacobian(x, u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps) * dt
        f = np.eye(7) + ac + ac @ ac * 0.5
        k1 = deriv(x, u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps)
        # the core's linearized step where every wheel's torque is linear in
        # its speed over the sample (this bank models no speed limit)
        reach = 1.5 * np.abs(k1[3:6]) * dt
        if np.all(np.abs(x[3:6]) - reach > np.maximum(3.0 * ws, 20.0 * eps)):
            g = k1 * dt
            return x + g + ac @ (g * 0.5 + ac @ g * (1.0 / 6.0)), f
        k2 = deriv(x + k1 * (dt / 2), u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps)
        k3 = deriv(x + k2 * (dt / 2), u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps)
        k4 = deriv(x + k3 * dt, u, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps)
        return x + (k1 + 2 * k2 + 2 * k3 + k4) * (dt / 6), f

    @jit
    def ekf_step(x, P, u, z, dt, q, r, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps):  # noqa: N803
        xn, f = propagate(x, u, dt, hyp, J, Jbi, A, Js, K, imax, b, c, d, ws, eps)
        P = f @ P @ f.T + np.diag(q)  # noqa: N806
        resid = z - xn[:6]
        S = P[:6, :6] + np.diag(r)  # noqa: N806
        L = np.linalg.cholesky(S)  # noqa: N806
        gain = P[:, :6] @ np.linalg.inv(S)
        xn = xn + gain @ resid
        ikh = np.eye(7)
        ikh[:, :6] -= gain
        P = ikh @ P @ ikh.T + gain @ np.diag(r) @ gain.T  # noqa: N806
        P = (P + P.T) * 0.5  # noqa: N806
        white = np.linalg.solve(L, resid)
        logdet = 2.0 * np.sum(np.log(np.diag(L)))
        ll = -0.5 * (white @ white + logdet + 6 * LN_2PI)
        return xn, P, ll

    @jit
    def bank_step(X, Ps, probs, u, z, dt, Q, r, floor, J, Jbi, A, Js, K, imax, b, c, d, ws, eps):  # noqa: N803
        n = X.shape[0]
        lp = np.zeros(n)
        for k in range(n):
            xk, pk, ll = ekf_step(
                X[k], Ps[k], u, z, dt, Q[k], r, k - 1, J, Jbi, A, Js, K, imax, b, c, d, ws, eps
            )
            X[k] = xk
            Ps[k] = pk
            lp[k] = np.log(probs[k]) + ll
        m = lp.max()
        e = np.exp(lp - m)
        probs[:] = floor + (1.0 - n * floor) * e / e.sum()
        best = np.argmax(probs)
        for k in range(n):
            if k != best and probs[k] <= 2.0 * floor:
                X[k, :6] = X[best, :6]
                var = Ps[k, 6, 6]
                Ps[k] = 0.0
                Ps[k, :6, :6] = Ps[best, :6, :6]
                Ps[k, 6, 6] = var
        return best

    return bank_step


class _Params:
    """The reference spacecraft and EMMAE tuning as arrays."""

    def __init__(self, cfg: SpacecraftConfig) -> None:
        w = cfg.wheels
        self.J = np.array(cfg.inertia, dtype=float)
        self.A = np.array([x.axis for x in w], dtype=float).T
        self.Js = np.array([x.inertia for x in w])
        self.K = np.array([x.motor_constant for x in w])
        self.imax = np.array([x.max_current for x in w])
        self.b = np.array([x.viscous for x in w])
        self.c = np.array([x.coulomb for x in w])
        self.d = np.array([x.stribeck for x in w])
        self.ws = np.array([x.stribeck_speed for x in w])
        self.eps = float(cfg.sign_eps)
        self.Jbi = np.linalg.inv(self.J - (self.A * self.Js) @ self.A.T)
        dt = cfg.sensors.dt
        q = np.zeros(7)
        q[:3] = (2e-3) ** 2 * dt / np.diag(self.J) ** 2
        q[3:6] = (1e-3) ** 2 * dt / self.Js**2
        self.Q = np.tile(q, (4, 1))
        self.Q[1:, 6] = (2e-2) ** 2 * dt
        s = cfg.sensors
        self.r = np.array([s.gyro_noise**2] * 3 + [s.wheel_speed_noise**2] * 3)
        self.floor = 1e-4
        self.dt = dt

    def args(self) -> tuple:
        return (
            self.J,
            self.Jbi,
            self.A,
            self.Js,
            self.K,
            self.imax,
            self.b,
            self.c,
            self.d,
            self.ws,
            self.eps,
        )

    def initial(self, z0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X = np.zeros((4, 7))  # noqa: N806
        X[:, :6] = z0
        Ps = np.zeros((4, 7, 7))  # noqa: N806
        for k in range(4):
            Ps[k, :6, :6] = np.diag(self.r)
            if k:
                Ps[k, 6, 6] = 0.1**2
        return X, Ps, np.full(4, 0.25)


def _time_bank(step: Callable[..., Any], p: _Params, z: np.ndarray, u: np.ndarray, n: int) -> float:
    X, Ps, probs = p.initial(z[0])  # noqa: N806
    args = p.args()
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        step(X, Ps, probs, u[k - 1], z[k], p.dt, p.Q, p.r, p.floor, *args)
    return (time.perf_counter() - t0) / n * 1e6


def _filterpy_bank(p: _Params, z: np.ndarray, u: np.ndarray, n: int) -> float | None:
    """The same bank with ``filterpy.kalman.ExtendedKalmanFilter`` objects."""
    try:
        from filterpy.kalman import ExtendedKalmanFilter
    except ImportError:
        return None
    # FilterPy does its own predict/update/likelihood; only the physics
    # (RK4 and the Jacobian) is shared with the NumPy bank.
    ns: dict[str, Any] = {}
    _expose_helpers(ns)
    filters = []
    X, Ps, probs = p.initial(z[0])  # noqa: N806
    h = np.hstack([np.eye(6), np.zeros((6, 1))])
    for k in range(4):
        f = ExtendedKalmanFilter(dim_x=7, dim_z=6)
        f.x = X[k].copy()
        f.P = Ps[k].copy()
        f.Q = np.diag(p.Q[k])
        f.R = np.diag(p.r)
        filters.append(f)
    args = p.args()
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        lp = np.zeros(4)
        for j, f in enumerate(filters):
            xn, fm = ns["propagate"](f.x, u[k - 1], p.dt, j - 1, *args)
            f.F = fm
            f.x = xn
            f.P = fm @ f.P @ fm.T + f.Q
            f.update(z[k], HJacobian=lambda x, h=h: h, Hx=lambda x: x[:6])
            lp[j] = math.log(probs[j]) + f.log_likelihood
        e = np.exp(lp - lp.max())
        probs = p.floor + (1 - 4 * p.floor) * e / e.sum()
        best = int(np.argmax(probs))
        for j, f in enumerate(filters):
            if j != best and probs[j] <= 2 * p.floor:
                f.x[:6] = filters[best].x[:6]
                var = f.P[6, 6]
                f.P = np.zeros((7, 7))
                f.P[:6, :6] = filters[best].P[:6, :6]
                f.P[6, 6] = var
    return (time.perf_counter() - t0) / n * 1e6


def _expose_helpers(ns: dict[str, Any]) -> None:
    """The plain-NumPy ``propagate`` of :func:`_build_kernels` for FilterPy."""
    captured: dict[str, Any] = {}

    def grab(f: Any) -> Any:
        captured[f.__name__] = f
        return f

    _build_kernels(grab)
    ns.update(captured)


def _per_call(fn: Callable[[int], Any], n: int) -> float:
    t0 = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - t0) / n * 1e6


def run_benchmarks(quick: bool = False) -> dict[str, Any]:
    """All the numbers of ``memmae bench`` as a dict (times in microseconds)."""
    cfg = SpacecraftConfig.reference()
    n_py = 300 if quick else 1400
    nominal = simulate(get_scenario("nofault"), cfg, seed=0)
    faulty = simulate(get_scenario("comparison"), cfg, seed=0)
    t, g, w, c = nominal.t, nominal.gyro, nominal.wheel_speed, nominal.cmd
    res: dict[str, Any] = {"quick": quick}

    def rows(run: Any) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
        # one sample as it would arrive: a time and three small float arrays
        a = run.arrays
        return [
            (float(a["t"][k]), a["gyro"][k].copy(), a["wheel_speed"][k].copy(), a["cmd"][k].copy())
            for k in range(len(a["t"]))
        ]

    nominal_rows, faulty_rows = rows(nominal), rows(faulty)

    def stepper(est: Any, data: list, offset: int = 0) -> Callable[[int], Any]:
        step = est.step
        return lambda k: step(*data[k + offset])

    res["memmae_step_us"] = _per_call(stepper(Memmae(cfg), nominal_rows), n_py)
    m = Memmae(cfg)
    for k in range(150):  # RW1 dead from 14 s: flagged by 15 s
        m.step(*faulty_rows[k])
    res["memmae_flagged_step_us"] = _per_call(stepper(m, faulty_rows, 150), min(n_py, 120))
    res["emmae_step_us"] = _per_call(stepper(Emmae(cfg), nominal_rows), n_py)
    res["emmae_full_step_us"] = _per_call(stepper(Emmae(cfg, full=True), nominal_rows), n_py)
    # batch: Rust cost per sample, and Python's overhead over it
    reps = 3 if quick else 10
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        Memmae(cfg).run(t, g, w, c)
        best = min(best, time.perf_counter() - t0)
    res["batch_samples_per_s"] = len(t) / best
    rust_us = best / len(t) * 1e6
    res["memmae_run_us_per_sample"] = rust_us
    res["python_step_overhead_us"] = res["memmae_step_us"] - rust_us
    full_best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        Emmae(cfg, full=True).run(t, g, w, c)
        full_best = min(full_best, time.perf_counter() - t0)
    res["emmae_full_run_us_per_sample"] = full_best / len(t) * 1e6
    res["ratio_emmae_full_over_memmae_nominal"] = res["emmae_full_run_us_per_sample"] / rust_us
    # simulate + diagnose the 150 s detection scenario
    det = get_scenario("detection")
    best = math.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        r = simulate(det, cfg, seed=0)
        Memmae(cfg).run(r.t, r.gyro, r.wheel_speed, r.cmd)
        best = min(best, time.perf_counter() - t0)
    res["simulate_diagnose_detection_ms"] = best * 1e3
    # the comparison bank, same data
    p = _Params(cfg)
    z = np.hstack([g, w])
    n_ref = 100 if quick else 400
    res["numpy_bank_step_us"] = _time_bank(_build_kernels(lambda f: f), p, z, c, n_ref)
    res["filterpy_bank_step_us"] = _filterpy_bank(p, z, c, n_ref)
    try:
        import numba
    except ImportError:
        res["numba_bank_step_us"] = None
    else:
        with warnings.catch_warnings():
            # numba's hint that '@' is faster on contiguous slices
            warnings.simplefilter("ignore", numba.NumbaPerformanceWarning)
            jitted = _build_kernels(numba.njit)
            _time_bank(jitted, p, z, c, 2)  # compile
        res["numba_bank_step_us"] = _time_bank(jitted, p, z, c, len(t) - 1)
    _fair_peer(res, cfg, faulty, reps)
    res["memmae_bank_step_us"] = res["emmae_step_us"]
    fp = res["filterpy_bank_step_us"]
    res["ratio_filterpy_over_memmae_bank"] = None if fp is None else fp / res["emmae_step_us"]
    res["ratio_numpy_over_memmae_bank"] = res["numpy_bank_step_us"] / res["emmae_step_us"]
    nb = res["numba_bank_step_us"]
    res["ratio_numba_over_memmae_bank"] = None if nb is None else nb / res["emmae_step_us"]
    return res


def _fair_peer(res: dict[str, Any], cfg: SpacecraftConfig, run: Any, reps: int) -> None:
    """The fair numba kernel against ``Emmae.run``, both over the whole run,
    interleaved repetitions, best of each; agreement checked on the way."""
    keys = (
        "numba_fair_bank_step_us",
        "numba_fair_full_bank_step_us",
        "emmae_run_us_per_sample",
        "ratio_numba_fair_over_memmae_bank",
        "ratio_numba_fair_over_memmae_full_bank",
        "numba_fair_bank_max_difference",
        "numba_fair_full_bank_max_difference",
        "numba_fair_bank_best_equal",
        "numba_fair_full_bank_best_equal",
    )
    from .fair_kernel import fair_bank_inputs, jitted, kernel_arguments

    try:
        kernel = jitted(cfg.wheel_count)
    except ImportError:
        res.update(dict.fromkeys(keys))
        return
    z = np.hstack([run.gyro, run.wheel_speed])
    args = (run.t, run.gyro, run.wheel_speed, run.cmd)
    n = len(run.t)
    for full, tag in ((False, "bank"), (True, "full_bank")):
        p = fair_bank_inputs(cfg, full)
        kargs = kernel_arguments(p)
        out = np.zeros((n, len(p["kind"])))
        kernel(run.t, z, run.cmd, *kargs, out)  # compiles on the first call
        ref = Emmae(cfg, full=full).run(*args)["hypothesis_probabilities"]
        res[f"numba_fair_{tag}_max_difference"] = float(np.abs(ref - out).max())
        res[f"numba_fair_{tag}_best_equal"] = bool((ref.argmax(1) == out.argmax(1)).all())
        t_nb, t_mm = math.inf, math.inf
        for _ in range(max(reps, 5)):
            t0 = time.perf_counter()
            kernel(run.t, z, run.cmd, *kargs, out)
            t_nb = min(t_nb, time.perf_counter() - t0)
            t0 = time.perf_counter()
            Emmae(cfg, full=full).run(*args)
            t_mm = min(t_mm, time.perf_counter() - t0)
        res[f"numba_fair_{tag}_step_us"] = t_nb / n * 1e6
        memmae_us = t_mm / n * 1e6
        if full:
            res["ratio_numba_fair_over_memmae_full_bank"] = t_nb / t_mm
        else:
            res["emmae_run_us_per_sample"] = memmae_us
            res["ratio_numba_fair_over_memmae_bank"] = t_nb / t_mm


def write_json(res: dict[str, Any], path: Path) -> None:
    """Writes the results as JSON."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(res, indent=2) + "\n")
