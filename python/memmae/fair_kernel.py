"""The EMMAE bank written the way an expert numba user would: one jitted
function over the whole run, every array preallocated, scalar loops over
the fixed sizes, the structure used (the measurement is the first six
states, so the update is six scalar updates; the covariance is symmetric,
so only its upper triangle is computed). It is the fair peer of memmae's
Rust core in ``memmae bench`` and is checked equal to ``memmae.Emmae`` in
the same run (:func:`fair_bank_inputs`, :func:`fair_bank_run`).

Same mathematics as the core, line for line: the filters' process model
(friction with a smooth sign and the Stribeck term, the motor's current
and speed limits, the gyroscopic body dynamics), the sample's step
(the linearized model's ``x + phi_1(A dt) f dt`` where every wheel's
torque is linear in its speed over the sample, RK4 elsewhere) with
``F = I + A dt + (A dt)^2 / 2``, the diagonal process noise, sequential
updates, the log-domain Bayesian weights with a floor, and the restart of
filters whose probability sits at the floor. Hypothesis kinds: 0 no fault,
1 the wheel's delivered torque (EMMAE), 2 to 5 the causes ``K``, ``b``,
``c``, bias (full EMMAE).

The source is plain Python; :func:`jitted` compiles it with ``numba.njit``
(``fastmath`` off, so it computes what is written).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["KERNEL_ARGUMENTS", "fair_bank_inputs", "fair_bank_run", "jitted", "kernel_arguments"]

LN_2PI = math.log(2.0 * math.pi)
STRIBECK_CUTOFF = 40.0
#: The core's linear region: beyond 3 Stribeck speeds and 20 sign widths.
LINEAR_STRIBECK = 3.0
LINEAR_SIGN = 20.0
RESTART_FACTOR = 2.0
#: Wheels, state and observation sizes: compile-time constants of the
#: jitted kernel (numba freezes globals), so every loop has a fixed trip
#: count the compiler unrolls and vectorizes, as an expert would write it.
NW = 3
SS = NW + 4
OS = NW + 3


def fair_bank_run(
    t: np.ndarray,
    z: np.ndarray,
    u: np.ndarray,
    kind: np.ndarray,
    wheel: np.ndarray,
    theta0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    q: np.ndarray,
    prior: np.ndarray,
    r: np.ndarray,
    floor: float,
    J: np.ndarray,  # noqa: N803 - physics names
    Jbi: np.ndarray,  # noqa: N803
    A: np.ndarray,  # noqa: N803
    Js: np.ndarray,  # noqa: N803
    K: np.ndarray,  # noqa: N803
    imax: np.ndarray,
    wmax: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    ws: np.ndarray,
    eps: float,
    probs_out: np.ndarray,
) -> None:
    """Runs the bank over samples ``1..n-1`` (sample 0 starts it) and
    writes every sample's hypothesis probabilities into ``probs_out``."""
    n_h = kind.shape[0]
    n = NW
    ss = SS
    os_ = OS
    X = np.zeros((n_h, ss))  # noqa: N806
    P = np.zeros((n_h, ss, ss))  # noqa: N806
    prob = np.full(n_h, 1.0 / n_h)
    ll = np.zeros(n_h)
    # scratch, allocated once
    tau = np.zeros(n)
    dsp = np.zeros(n)
    dth = np.zeros(n)
    ac = np.zeros((ss, ss))
    F = np.zeros((ss, ss))  # noqa: N806
    FP = np.zeros((ss, ss))  # noqa: N806
    y = np.zeros(ss)
    stages = np.zeros((4, ss))  # RK4's k1..k4
    tmp = np.zeros(ss)
    col = np.zeros(ss)
    h3 = np.zeros(3)
    dw = np.zeros(3)
    m3 = np.zeros((3, 3))
    dwdw = np.zeros((3, 3))
    dwdW = np.zeros((3, n))  # noqa: N806
    dwdth = np.zeros(3)
    lp = np.zeros(n_h)
    for k in range(n_h):
        for i in range(os_):
            X[k, i] = z[0, i]
            P[k, i, i] = r[i]
        X[k, ss - 1] = theta0[k]
        if kind[k] != 0:
            P[k, ss - 1, ss - 1] = prior[k] * prior[k]
    for i in range(n_h):
        probs_out[0, i] = prob[i]

    for step in range(1, t.shape[0]):
        dt = t[step] - t[step - 1]
        for k in range(n_h):
            x = X[k]
            # -- torques at x: net torque, d/dW, d/dtheta --------------------
            _torques(
                x, u[step - 1], kind[k], wheel[k], n, K, imax, wmax, b, c, d, ws, eps, tau, dsp, dth
            )
            # -- Jacobian (analytic), F = I + Ac + Ac^2/2 ---------------------
            _jacobian(x, n, J, Jbi, A, Js, dsp, dth, h3, m3, dwdw, dwdW, dwdth, ac, dt)
            # the parameter is constant: the last row of Ac is zero
            for i in range(ss - 1):
                for j in range(ss):
                    v = 0.0
                    for m in range(ss - 1):
                        v += ac[i, m] * ac[m, j]
                    F[i, j] = ac[i, j] + 0.5 * v + (1.0 if i == j else 0.0)
            for j in range(ss):
                F[ss - 1, j] = 1.0 if j == ss - 1 else 0.0
            # -- the sample: the linearized model's step where every wheel's
            # torque is linear in its speed over the sample, else RK4 (one
            # substep, the first stage sharing the torques) --------------------
            _deriv(x, n, J, Jbi, A, Js, tau, h3, dw, stages[0])
            linear = True
            for i in range(n):
                reach = 1.5 * abs(stages[0, 3 + i]) * dt
                w = abs(x[3 + i])
                region = max(LINEAR_STRIBECK * ws[i], LINEAR_SIGN * eps)
                if not (w - reach > region and w + reach < wmax[i]):
                    linear = False
            if linear:
                # x + phi_1(Ac) f dt, phi_1(Z) = I + Z/2 + Z^2/6
                for i in range(ss):
                    col[i] = stages[0, i] * dt
                for i in range(ss - 1):
                    v = 0.0
                    for m in range(ss - 1):
                        v += ac[i, m] * col[m]
                    tmp[i] = v
                tmp[ss - 1] = 0.0
                for i in range(ss):
                    y[i] = x[i] + col[i]
                for i in range(ss - 1):
                    v = 0.0
                    for m in range(ss - 1):
                        v += ac[i, m] * (col[m] * 0.5 + tmp[m] * (1.0 / 6.0))
                    y[i] += v
            else:
                for st in range(1, 4):
                    h = dt if st == 3 else dt / 2.0
                    for i in range(ss):
                        tmp[i] = x[i] + stages[st - 1, i] * h
                    _torques(
                        tmp,
                        u[step - 1],
                        kind[k],
                        wheel[k],
                        n,
                        K,
                        imax,
                        wmax,
                        b,
                        c,
                        d,
                        ws,
                        eps,
                        tau,
                        dsp,
                        dth,
                    )
                    _deriv(tmp, n, J, Jbi, A, Js, tau, h3, dw, stages[st])
                for i in range(ss):
                    y[i] = x[i] + (
                        stages[0, i] + (stages[1, i] + stages[2, i]) * 2.0 + stages[3, i]
                    ) * (dt / 6.0)
            # -- predict: P = F P F^T + diag(q), upper triangle ---------------
            p = P[k]
            for i in range(ss):
                for j in range(ss):
                    v = 0.0
                    for m in range(ss):
                        v += F[i, m] * p[m, j]
                    FP[i, j] = v
            for i in range(ss):
                for j in range(i, ss):
                    v = 0.0
                    for m in range(ss):
                        v += FP[i, m] * F[j, m]
                    if i == j:
                        v += q[k, i]
                    p[i, j] = v
                    p[j, i] = v
            for i in range(ss):
                x[i] = y[i]
            # -- update: six scalar updates -----------------------------------
            quad = 0.0
            det = 1.0
            for i in range(os_):
                nu = z[step, i] - x[i]
                s = p[i, i] + r[i]
                inv = 1.0 / s
                for a in range(ss):
                    col[a] = p[a, i]
                for a in range(ss):
                    x[a] += col[a] * inv * nu
                for a in range(ss):
                    ga = col[a] * inv
                    for bb in range(a, ss):
                        v = p[a, bb] - ga * col[bb]
                        p[a, bb] = v
                        p[bb, a] = v
                quad += nu * nu * inv
                det *= s
            ll[k] = -0.5 * (quad + math.log(det) + os_ * LN_2PI)
            th = x[ss - 1]
            x[ss - 1] = min(max(th, lo[k]), hi[k])
        # -- Bayesian weights with a floor ----------------------------------
        mx = -np.inf
        for k in range(n_h):
            lp[k] = math.log(prob[k]) + ll[k]
            mx = max(mx, lp[k])
        tot = 0.0
        for k in range(n_h):
            tot += math.exp(lp[k] - mx)
        scale = 1.0 - n_h * floor
        for k in range(n_h):
            prob[k] = floor + scale * math.exp(lp[k] - mx) / tot
        best = 0
        for k in range(1, n_h):
            if prob[k] > prob[best]:
                best = k
        for k in range(n_h):
            if k != best and prob[k] <= RESTART_FACTOR * floor:
                var = P[k, ss - 1, ss - 1]
                for i in range(os_):
                    X[k, i] = X[best, i]
                for i in range(ss):
                    for j in range(ss):
                        P[k, i, j] = P[best, i, j] if (i < os_ and j < os_) else 0.0
                P[k, ss - 1, ss - 1] = var
        for k in range(n_h):
            probs_out[step, k] = prob[k]


def _torques(x, u, kind, wheel, n, K, imax, wmax, b, c, d, ws, eps, tau, dsp, dth):  # noqa: N803
    for i in range(n):
        w = x[3 + i]
        th = x[n + 3]
        scale, bias, vis, cou = 1.0, 0.0, b[i], c[i]
        own = i == wheel
        if own:
            if kind == 2:
                scale = th
            elif kind == 3:
                vis = th
            elif kind == 4:
                cou = th
            elif kind == 5:
                bias = th
        s = math.tanh(w / eps)
        xx = w / ws[i]
        st = 0.0 if xx * xx > STRIBECK_CUTOFF else d[i] * math.exp(-xx * xx)
        f = vis * w + s * (cou + st)
        df = vis + (1.0 - s * s) / eps * (cou + st) + s * st * (-2.0 * w / (ws[i] * ws[i]))
        cur = min(max(u[i] / K[i], -imax[i]), imax[i])
        if own and kind == 1:
            m = th
        else:
            m = scale * K[i] * cur + bias
            if abs(w) >= wmax[i] and m * w > 0.0:
                m = 0.0
        tau[i] = m - f
        dsp[i] = -df
        if not own or kind == 0:
            dth[i] = 0.0
        elif kind == 1 or kind == 5:
            dth[i] = 1.0
        elif kind == 2:
            dth[i] = K[i] * cur
        elif kind == 3:
            dth[i] = -w
        else:
            dth[i] = -s


def _momentum(x, n, J, A, Js, h3):  # noqa: N803
    for r in range(3):
        v = J[r, 0] * x[0] + J[r, 1] * x[1] + J[r, 2] * x[2]
        for i in range(n):
            v += A[r, i] * Js[i] * x[3 + i]
        h3[r] = v


def _deriv(x, n, J, Jbi, A, Js, tau, h3, dw, out):  # noqa: N803
    _momentum(x, n, J, A, Js, h3)
    # -(w x H) - A tau
    e0 = -(x[1] * h3[2] - x[2] * h3[1])
    e1 = -(x[2] * h3[0] - x[0] * h3[2])
    e2 = -(x[0] * h3[1] - x[1] * h3[0])
    for i in range(n):
        e0 -= A[0, i] * tau[i]
        e1 -= A[1, i] * tau[i]
        e2 -= A[2, i] * tau[i]
    for r in range(3):
        dw[r] = Jbi[r, 0] * e0 + Jbi[r, 1] * e1 + Jbi[r, 2] * e2
        out[r] = dw[r]
    for i in range(n):
        out[3 + i] = tau[i] / Js[i] - (A[0, i] * dw[0] + A[1, i] * dw[1] + A[2, i] * dw[2])
    out[n + 3] = 0.0


def _jacobian(x, n, J, Jbi, A, Js, dsp, dth, h3, m3, dwdw, dwdW, dwdth, ac, dt):  # noqa: N803
    ss = SS
    _momentum(x, n, J, A, Js, h3)
    w0, w1, w2 = x[0], x[1], x[2]
    # skew(H) - skew(w) J, column by column
    for cc in range(3):
        j0, j1, j2 = J[0, cc], J[1, cc], J[2, cc]
        m3[0, cc] = -(-w2 * j1 + w1 * j2)
        m3[1, cc] = -(w2 * j0 - w0 * j2)
        m3[2, cc] = -(-w1 * j0 + w0 * j1)
    m3[1, 0] += h3[2]
    m3[2, 0] -= h3[1]
    m3[0, 1] -= h3[2]
    m3[2, 1] += h3[0]
    m3[0, 2] += h3[1]
    m3[1, 2] -= h3[0]
    for r in range(3):
        for cc in range(3):
            dwdw[r, cc] = Jbi[r, 0] * m3[0, cc] + Jbi[r, 1] * m3[1, cc] + Jbi[r, 2] * m3[2, cc]
    for i in range(n):
        a0, a1, a2 = A[0, i], A[1, i], A[2, i]
        # -(skew(w) a) Js - a dsp
        v0 = -(-w2 * a1 + w1 * a2) * Js[i] - a0 * dsp[i]
        v1 = -(w2 * a0 - w0 * a2) * Js[i] - a1 * dsp[i]
        v2 = -(-w1 * a0 + w0 * a1) * Js[i] - a2 * dsp[i]
        for r in range(3):
            dwdW[r, i] = Jbi[r, 0] * v0 + Jbi[r, 1] * v1 + Jbi[r, 2] * v2
    for r in range(3):
        v = 0.0
        for i in range(n):
            v -= (Jbi[r, 0] * A[0, i] + Jbi[r, 1] * A[1, i] + Jbi[r, 2] * A[2, i]) * dth[i]
        dwdth[r] = v
    for i in range(ss):
        for j in range(ss):
            ac[i, j] = 0.0
    for r in range(3):
        for cc in range(3):
            ac[r, cc] = dwdw[r, cc] * dt
        for i in range(n):
            ac[r, 3 + i] = dwdW[r, i] * dt
        ac[r, n + 3] = dwdth[r] * dt
    for i in range(n):
        a0, a1, a2 = A[0, i], A[1, i], A[2, i]
        for cc in range(3):
            ac[3 + i, cc] = -(a0 * dwdw[0, cc] + a1 * dwdw[1, cc] + a2 * dwdw[2, cc]) * dt
        for kk in range(n):
            own = dsp[i] / Js[i] if i == kk else 0.0
            ac[3 + i, 3 + kk] = (
                own - (a0 * dwdW[0, kk] + a1 * dwdW[1, kk] + a2 * dwdW[2, kk])
            ) * dt
        ac[3 + i, n + 3] = (dth[i] / Js[i] - (a0 * dwdth[0] + a1 * dwdth[1] + a2 * dwdth[2])) * dt


def jitted(wheels: int = 3) -> Any:
    """The kernel compiled with numba for ``wheels`` wheels (``ImportError``
    without numba). Compiling for another wheel count recompiles."""
    import numba

    g = globals()
    g["NW"], g["SS"], g["OS"] = wheels, wheels + 4, wheels + 3
    opts = {"cache": False, "fastmath": False, "nogil": True}
    helpers = ("_torques", "_momentum", "_deriv", "_jacobian")
    python = {name: getattr(g[name], "py_func", g[name]) for name in helpers}
    for name in helpers:
        # inlined into the run (numba's IR inlining), as an expert would;
        # numba compiles at the first call and reads these globals then
        g[name] = numba.njit(inline="always", **opts)(python[name])
    return numba.njit(**opts)(getattr(fair_bank_run, "py_func", fair_bank_run))


#: The keys of :func:`fair_bank_inputs`, in the order :func:`fair_bank_run`
#: takes them after ``t, z, u``.
KERNEL_ARGUMENTS = (
    "kind", "wheel", "theta0", "lo", "hi", "q", "prior", "r", "floor", "J", "Jbi",
    "A", "Js", "K", "imax", "wmax", "b", "c", "d", "ws", "eps",
)  # fmt: skip


def kernel_arguments(inputs: dict[str, Any]) -> list[Any]:
    """:func:`fair_bank_inputs`' arrays in the kernel's argument order."""
    return [inputs[k] for k in KERNEL_ARGUMENTS]


def fair_bank_inputs(cfg: Any, full: bool = False) -> dict[str, Any]:
    """The kernel's hypothesis and model arrays for ``memmae.Emmae(cfg,
    full=full)`` with its default tuning (from the core's tables)."""
    from . import _core

    w = cfg.wheels
    n = len(w)
    J = np.array(cfg.inertia, dtype=float)  # noqa: N806
    A = np.array([x.axis for x in w], dtype=float).T  # noqa: N806
    Js = np.array([x.inertia for x in w])  # noqa: N806
    opts = {o["key"]: o.get("default") for o in _core.OPTIONS}
    dt = cfg.sensors.dt
    btn = float(opts.get("body_torque_noise") or 2e-3)
    wtn = float(opts.get("wheel_torque_noise") or 1e-3)
    rw = float(opts.get("torque_random_walk") or 2e-2)
    floor = float(opts.get("probability_floor") or 1e-4)
    causes = list(_core.CAUSES)
    kinds, wheels, th0, lo, hi, qn, prior = [0], [-1], [0.0], [-np.inf], [np.inf], [0.0], [0.0]
    for i in range(n):
        if not full:
            kinds.append(1)
            wheels.append(i)
            th0.append(0.0)
            lo.append(-np.inf)
            hi.append(np.inf)
            qn.append(rw)
            prior.append(0.1)
            continue
        for k, cz in enumerate(causes):
            kinds.append(2 + k)
            wheels.append(i)
            th0.append([1.0, w[i].viscous, w[i].coulomb, 0.0][k])
            lo.append(cz["min"])
            hi.append(cz["max"])
            qn.append(cz["process_noise"])
            prior.append(cz["prior_std"])
    q = np.zeros((len(kinds), n + 4))
    q[:, :3] = btn**2 * dt / np.diag(J) ** 2
    q[:, 3 : 3 + n] = wtn**2 * dt / Js**2
    q[:, n + 3] = np.array(qn) ** 2 * dt
    s = cfg.sensors
    return {
        "kind": np.array(kinds, dtype=np.int64),
        "wheel": np.array(wheels, dtype=np.int64),
        "theta0": np.array(th0),
        "lo": np.array(lo),
        "hi": np.array(hi),
        "q": q,
        "prior": np.array(prior),
        "r": np.array([s.gyro_noise**2] * 3 + [s.wheel_speed_noise**2] * n),
        "floor": floor,
        "J": J,
        "Jbi": np.linalg.inv(J - (A * Js) @ A.T),
        "A": np.ascontiguousarray(A),
        "Js": Js,
        "K": np.array([x.motor_constant for x in w]),
        "imax": np.array([x.max_current for x in w]),
        "wmax": np.array([x.max_speed for x in w]),
        "b": np.array([x.viscous for x in w]),
        "c": np.array([x.coulomb for x in w]),
        "d": np.array([x.stribeck for x in w]),
        "ws": np.array([x.stribeck_speed for x in w]),
        "eps": float(cfg.sign_eps),
    }
