"""The ideal plant, compiled: the disturbance's closed forms and
:meth:`wmr.plants.ideal.IdealPlant.step` for run ``i`` of the state array ``p`` (one row per
quantity, one column per run), the same operations in the same order; :func:`step_all`, every
run's step on numba's threads for a controller outside the kernel.

A disturbance channel is a row of the tables made by :func:`wmr.kernel.pack.signal_tables`:
its sinusoid terms ``(A, w, phi)`` and its switched polynomial terms ``(c, t0, degree)``, in
:class:`wmr.scenario.disturbances.ChannelSignal`'s order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from wmr.kernel.geometry import arc_step
from wmr.kernel.jit import njit

FAIL_ENVELOPE = 2.0  # the plant's state left its envelope (the ``fail`` code of the loops)

# -- rows of the plant state p
(
    P_X,
    P_Y,
    P_TH,
    P_V,
    P_W,
    P_WR,  # wheel speeds [rad/s]
    P_WL,
    P_DV,  # the disturbance at the current time [N, N m]
    P_DW,
    P_F1V,  # its antiderivatives there
    P_F2V,
    P_F1W,
    P_F2W,
    P_INV_MV,  # 1 / (m_v + payload) [1/kg]
    P_EVENT,  # the next payload event's index
    P_TA_R,  # the torques applied over the last step [N m] (what the controller sees next)
    P_TA_L,
) = range(17)
N_P = 17

# -- rows of the plant parameters q (the true robot, the actuator)
Q_INV_MW, Q_INV_R, Q_BIG_R_OVER_R, Q_BIG_R, Q_LO, Q_HI = range(6)
N_Q = 6

#: The ideal plant's envelope (wmr.plants.ideal) [m/s], [rad/s].
ENVELOPE = 1e6


@njit(inline="always")
def disturbance(sig: int, t: float, sines, n_sin, polys, n_poly):
    """:meth:`wmr.scenario.disturbances.ChannelSignal.eval` of table row ``sig``:
    ``(d(t), F1(t), F2(t))``."""
    ns = n_sin[sig]
    npoly = n_poly[sig]
    if ns == 1 and npoly == 0:  # one sinusoid: ChannelSignal's own shortcut
        a = sines[sig, 0, 0]
        w = sines[sig, 0, 1]
        arg = w * t + sines[sig, 0, 2]
        sn = math.sin(arg)
        return a * sn, -a * math.cos(arg) / w, -a * sn / (w * w)
    d = f1 = f2 = 0.0
    for p in range(ns):
        a = sines[sig, p, 0]
        w = sines[sig, p, 1]
        arg = w * t + sines[sig, p, 2]
        s = math.sin(arg)
        d += a * s
        f1 -= a * math.cos(arg) / w
        f2 -= a * s / (w * w)
    for p in range(npoly):
        c = polys[sig, p, 0]
        t0 = polys[sig, p, 1]
        if t > t0:
            tau = t - t0
            if polys[sig, p, 2] == 0.0:
                d += c
                f1 += c * tau
                f2 += 0.5 * c * tau * tau
            else:
                d += c * tau
                f1 += 0.5 * c * tau * tau
                f2 += c * tau * tau * tau / 6.0
        elif t == t0 and polys[sig, p, 2] == 0.0:
            d += c  # a step is on at its switching instant
    return d, f1, f2


@njit(inline="always")
def wheel_speeds(p, q, i: int) -> None:
    """Rolling without slipping: ``(v +- R omega) / r`` into the wheel-speed rows."""
    v = p[P_V, i]
    wR = p[P_W, i] * q[Q_BIG_R, i]
    p[P_WR, i] = (v + wR) * q[Q_INV_R, i]
    p[P_WL, i] = (v - wR) * q[Q_INV_R, i]


@njit(inline="always")
def reset(p, q, i: int, x, y, th, v, w, sig_v, sig_w, sines, n_sin, polys, n_poly, inv_mv):
    """The plant of run ``i`` at rest at the pose ``(x, y, th)`` moving at ``(v, w)``, the
    disturbance and its integrals at t = 0, no payload (``inv_mv`` = 1 / m_v)."""
    p[P_X, i] = x
    p[P_Y, i] = y
    p[P_TH, i] = th
    p[P_V, i] = v
    p[P_W, i] = w
    p[P_INV_MV, i] = inv_mv
    p[P_EVENT, i] = 0.0
    p[P_TA_R, i] = 0.0
    p[P_TA_L, i] = 0.0
    wheel_speeds(p, q, i)
    p[P_DV, i], p[P_F1V, i], p[P_F2V, i] = disturbance(sig_v, 0.0, sines, n_sin, polys, n_poly)
    p[P_DW, i], p[P_F1W, i], p[P_F2W, i] = disturbance(sig_w, 0.0, sines, n_sin, polys, n_poly)


@njit(inline="always")
def active(sig: int, n_sin, n_poly) -> bool:
    """Whether table row ``sig`` has any term (a channel without one leaves the step alone)."""
    return n_sin[sig] + n_poly[sig] > 0


@njit(inline="always")
def step(p, q, i, k, h, tau_r, tau_l, sig_v, sig_w, sines, n_sin, polys, n_poly, ev_step, ev_inv):
    """Hold the applied torques ``tau_r, tau_l`` [N m] over control step ``k`` (of ``h``
    seconds): True if the new state is inside the envelope (NaN is not), and then the state
    advanced; False leaves ``(v, omega)`` of the failed step in the velocity rows. The
    disturbance at the step's end is evaluated here (:func:`step_with` takes it given)."""
    t1 = (k + 1) * h
    on_v = active(sig_v, n_sin, n_poly)
    on_w = active(sig_w, n_sin, n_poly)
    d_v = f1_v = f2_v = d_w = f1_w = f2_w = 0.0
    if on_v:
        d_v, f1_v, f2_v = disturbance(sig_v, t1, sines, n_sin, polys, n_poly)
    if on_w:
        d_w, f1_w, f2_w = disturbance(sig_w, t1, sines, n_sin, polys, n_poly)
    return step_with(
        p, q, i, k, h, tau_r, tau_l, on_v, d_v, f1_v, f2_v, on_w, d_w, f1_w, f2_w, ev_step, ev_inv
    )


@njit(inline="always")
def step_with(
    p, q, i, k, h, tau_r, tau_l, on_v, d_v, f1_v, f2_v, on_w, d_w, f1_w, f2_w, ev_step, ev_inv
):
    """:func:`step` with the disturbance at the step's end ``(k + 1) h`` given per channel:
    ``on_*`` whether the channel has terms, ``d, F1, F2`` there (:func:`disturbance`, the same
    floats whoever evaluated them: the loop shares one evaluation among the runs of a table
    row)."""
    e = int(p[P_EVENT, i])
    while e < ev_step.shape[1] and ev_step[i, e] >= 0 and k >= ev_step[i, e]:
        p[P_INV_MV, i] = ev_inv[i, e]  # payload events due: 1 / (m_v + payload)
        e += 1
    p[P_EVENT, i] = e
    inv_mv = p[P_INV_MV, i]
    inv_mw = q[Q_INV_MW, i]
    tau_v = (tau_r + tau_l) * q[Q_INV_R, i]
    tau_w = (tau_r - tau_l) * q[Q_BIG_R_OVER_R, i]
    v0 = p[P_V, i]
    w0 = p[P_W, i]
    ds = v0 * h + 0.5 * tau_v * h * h * inv_mv
    dpsi = w0 * h + 0.5 * tau_w * h * h * inv_mw
    dv = tau_v * h * inv_mv
    dw = tau_w * h * inv_mw
    if on_v:
        f1v = p[P_F1V, i]
        dv -= (f1_v - f1v) * inv_mv
        ds -= (f2_v - p[P_F2V, i] - f1v * h) * inv_mv
        p[P_DV, i], p[P_F1V, i], p[P_F2V, i] = d_v, f1_v, f2_v
    if on_w:
        f1w = p[P_F1W, i]
        dw -= (f1_w - f1w) * inv_mw
        dpsi -= (f2_w - p[P_F2W, i] - f1w * h) * inv_mw
        p[P_DW, i], p[P_F1W, i], p[P_F2W, i] = d_w, f1_w, f2_w
    v1 = v0 + dv
    w1 = w0 + dw
    p[P_V, i] = v1
    p[P_W, i] = w1
    if not (-ENVELOPE <= v1 <= ENVELOPE and -ENVELOPE <= w1 <= ENVELOPE):
        return False
    p[P_X, i], p[P_Y, i], p[P_TH, i] = arc_step(p[P_X, i], p[P_Y, i], p[P_TH, i], ds, dpsi)
    wheel_speeds(p, q, i)
    return True


@njit(parallel=True)
def step_all(
    k, dt, u_r, u_l, p, q, sig, sines, n_sin, polys, n_poly, ev_step, ev_inv, status, fail
):
    """Control step ``k`` of every live run with the applied torques ``u_r[i], u_l[i]``
    (:func:`step`), on numba's threads: the plant's half of a step whose
    controller runs outside the kernel; a run leaving the envelope is stopped at ``k + 1``."""
    for i in prange(p.shape[1]):
        if status[i] < 0:
            j = np.int64(i)
            p[P_TA_R, j] = u_r[j]
            p[P_TA_L, j] = u_l[j]
            if not step(
                p,
                q,
                j,
                k,
                dt,
                u_r[j],
                u_l[j],
                sig[0, j],
                sig[1, j],
                sines,
                n_sin,
                polys,
                n_poly,
                ev_step,
                ev_inv,
            ):
                status[j] = k + 1
                fail[0, j] = FAIL_ENVELOPE
                fail[1, j] = p[P_V, j]
                fail[2, j] = p[P_W, j]
