"""The closed loop on the ideal plant, compiled: a range of control steps of every live run,
one run after the other (a run's state stays in the cache while it runs; runs are
independent, so the order changes nothing).

Per control step the protocol of :mod:`wmr.loop` with the built-in controller: measure (the
plant's state plus the pre-drawn noise; the reference; the pose error of eq. 32) -> the
controller (:func:`wmr.kernel.controller.control`) -> the finite-torque check -> the torque
source's clip (through an actuator delay's ring of past commands) -> record (the kept runs'
samples, every run's metrics) -> the plant's exact step (:func:`wmr.kernel.plant.step_with`)
and its envelope. The disturbance a channel's
terms give at the step's end is the same for every run of its table row: a batch evaluates it
once per row and step (:func:`table_block`), before the runs' loop, a block of steps at a time.
A run that fails is stopped at that step: ``status[i]`` is the step, ``fail[:, i]`` what
failed (:data:`FAIL_TORQUE` with the two torques, or :data:`FAIL_ENVELOPE` with ``v,
omega``); the others go on.

The recorded signals, in the rows of ``rec[r]`` (``r = rec_row[i]``, -1: not kept): the
loop's (:data:`wmr.trace.LOOP_SIGNALS`), in trajectory mode the reference and the pose error,
with noise what the controller measured, then the controller's (the first rows of its state).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from wmr.kernel import metrics as KM
from wmr.kernel import plant as KP
from wmr.kernel.controller import control
from wmr.kernel.jit import njit
from wmr.kernel.step import delayed, record, reference

FAIL_TORQUE = 1.0  # a non-finite wheel torque from the controller
FAIL_ENVELOPE = KP.FAIL_ENVELOPE  # the plant's state left its envelope

#: Table rows x steps of the shared disturbance evaluated at once (the block of steps shrinks
#: with more rows, to :data:`MIN_BLOCK` at least): 2**18 x 3 floats, 6 MiB.
TABLE_ELEMENTS = 1 << 18
MIN_BLOCK = 64


def table_block(n_runs: int, n_rows: int) -> int:
    """The steps per block of the shared disturbance table (the ``block`` of :func:`run`): 0,
    each run evaluates its own, for a single run or more table rows than runs (each run reads
    two rows, so a table of at most a row per run saves at least half the evaluations); else
    :data:`TABLE_ELEMENTS` over the rows, :data:`MIN_BLOCK` at least."""
    if n_runs < 2 or n_rows > n_runs:
        return 0
    return max(MIN_BLOCK, TABLE_ELEMENTS // max(n_rows, 1))


@njit
def reset(p, q, pose, vel, sig, sines, n_sin, polys, n_poly, inv_mv, status) -> None:
    """Every run's plant at its initial pose and velocity; a run that starts outside the
    envelope is stopped at step 0 (its single plant refuses it)."""
    for i in range(p.shape[1]):
        KP.reset(
            p,
            q,
            i,
            pose[0, i],
            pose[1, i],
            pose[2, i],
            vel[0, i],
            vel[1, i],
            sig[0, i],
            sig[1, i],
            sines,
            n_sin,
            polys,
            n_poly,
            inv_mv[i],
        )
        v, w = vel[0, i], vel[1, i]
        if not (abs(v) <= KP.ENVELOPE and abs(w) <= KP.ENVELOPE):
            status[i] = 0


@njit
def run(
    k0,
    k1,
    n_steps,
    every,
    dt,
    traj,
    noisy,
    obs,
    law,
    aw,
    demand,
    c,
    s,
    p,
    q,
    ref,
    rtab,
    delay,
    ring,
    sig,
    sines,
    n_sin,
    polys,
    n_poly,
    block,
    ev_step,
    ev_inv,
    noise,
    rec_row,
    rec,
    mt,
    n_rec,
    ss,
    fin,
    m_nom,
    status,
    fail,
) -> None:
    """Control steps ``k0 .. min(k1, n_steps + 1) - 1`` of every live run (``status < 0``);
    ``noise[i, k - k0]``: run i's ``(v, omega)`` noise at step k (read when ``noisy``).
    ``block`` > 0 (:func:`table_block`): the disturbance of each table row is evaluated once
    per step into a table, ``block`` steps at a time, and every run of the row reads it; 0:
    each run evaluates its own. The same function at the same time: the same floats."""
    base_noise = 18 if traj else 12
    base_ctrl = base_noise + (2 if noisy else 0)
    n_ctrl = 14 if demand else 12
    k_end = min(k1, n_steps + 1)
    shared = block > 0
    if shared:  # the disturbance of each table row, once per step, before the runs' loop
        blk = block
        tab = np.empty((n_sin.shape[0], min(blk, max(k_end - k0, 1)), 3))
    else:
        blk = max(k_end - k0, 1)
        tab = np.empty((1, 1, 3))
    for b0 in range(k0, k_end, blk):
        b1 = min(k_end, b0 + blk)
        if shared:
            _table(tab, b0, b1, dt, sines, n_sin, polys, n_poly)
        _runs(
            b0,
            b1,
            k0,
            n_steps,
            every,
            dt,
            traj,
            noisy,
            obs,
            law,
            aw,
            demand,
            c,
            s,
            p,
            q,
            ref,
            rtab,
            delay,
            ring,
            sig,
            sines,
            n_sin,
            polys,
            n_poly,
            shared,
            tab,
            ev_step,
            ev_inv,
            noise,
            rec_row,
            rec,
            mt,
            n_rec,
            ss,
            fin,
            m_nom,
            status,
            fail,
            base_noise,
            base_ctrl,
            n_ctrl,
        )


@njit
def _table(tab, b0, b1, dt, sines, n_sin, polys, n_poly) -> None:
    """``tab[row, k - b0]``: table row ``row``'s ``(d, F1, F2)`` at the end ``(k + 1) dt`` of
    steps ``k = b0 .. b1 - 1`` (the rows without terms left alone: no run reads them). On one
    thread: at most a row per run, so at most half the evaluations of the per-run path, and
    one parallel function less to compile."""
    for row in range(tab.shape[0]):
        if KP.active(row, n_sin, n_poly):
            for kk in range(b1 - b0):
                d, f1, f2 = KP.disturbance(row, (b0 + kk + 1) * dt, sines, n_sin, polys, n_poly)
                tab[row, kk, 0] = d
                tab[row, kk, 1] = f1
                tab[row, kk, 2] = f2


@njit(parallel=True)
def _runs(
    b0,
    b1,
    k0,
    n_steps,
    every,
    dt,
    traj,
    noisy,
    obs,
    law,
    aw,
    demand,
    c,
    s,
    p,
    q,
    ref,
    rtab,
    delay,
    ring,
    sig,
    sines,
    n_sin,
    polys,
    n_poly,
    shared,
    tab,
    ev_step,
    ev_inv,
    noise,
    rec_row,
    rec,
    mt,
    n_rec,
    ss,
    fin,
    m_nom,
    status,
    fail,
    base_noise,
    base_ctrl,
    n_ctrl,
) -> None:
    """Steps ``b0 .. b1 - 1`` of every live run (the noise block starts at ``k0``; with
    ``shared`` the disturbance is read from ``tab``, whose steps start at ``b0``)."""
    for i in prange(c.shape[1]):
        if status[i] < 0:
            _run_one(
                np.int64(i),  # the prange index is unsigned: one signature, one compile
                b0,
                b1,
                k0,
                n_steps,
                every,
                dt,
                traj,
                noisy,
                obs,
                law,
                aw,
                demand,
                c,
                s,
                p,
                q,
                ref,
                rtab,
                delay,
                ring,
                sig,
                sines,
                n_sin,
                polys,
                n_poly,
                shared,
                tab,
                ev_step,
                ev_inv,
                noise,
                rec_row,
                rec,
                mt,
                n_rec,
                ss,
                fin,
                m_nom,
                status,
                fail,
                base_noise,
                base_ctrl,
                n_ctrl,
            )


@njit
def _run_one(
    i,
    b0,
    b1,
    k0,
    n_steps,
    every,
    dt,
    traj,
    noisy,
    obs,
    law,
    aw,
    demand,
    c,
    s,
    p,
    q,
    ref,
    rtab,
    delay,
    ring,
    sig,
    sines,
    n_sin,
    polys,
    n_poly,
    shared,
    tab,
    ev_step,
    ev_inv,
    noise,
    rec_row,
    rec,
    mt,
    n_rec,
    ss,
    fin,
    m_nom,
    status,
    fail,
    base_noise,
    base_ctrl,
    n_ctrl,
) -> None:
    """Steps ``b0 .. b1 - 1`` of live run ``i`` (:func:`_runs`); its own function, so that
    numba's parallel passes see only the loop across runs (compiling the whole step inside
    the ``prange`` took most of the kernels' compile time)."""
    r = rec_row[i]
    m_v = m_nom[0, i]
    m_w = m_nom[1, i]
    lo = q[KP.Q_LO, i]
    hi = q[KP.Q_HI, i]
    sv = sig[0, i]
    sw = sig[1, i]
    on_v = KP.active(sv, n_sin, n_poly)
    on_w = KP.active(sw, n_sin, n_poly)
    for k in range(b0, b1):
        # 1. measure
        t = k * dt
        v = p[KP.P_V, i]
        w = p[KP.P_W, i]
        if noisy:
            v += noise[i, k - k0, 0]
            w += noise[i, k - k0, 1]
        x = p[KP.P_X, i]
        y = p[KP.P_Y, i]
        th = p[KP.P_TH, i]
        m1, m2, m3, m4, m5, x_r, y_r, th_r, x_e, y_e, th_e = reference(
            traj, ref, rtab, i, k, t, x, y, th
        )
        # 2. compute
        tau_r, tau_l = control(
            obs,
            law,
            aw,
            traj,
            k == 0,
            c,
            s,
            i,
            v,
            w,
            m1,
            m2,
            m3,
            m4,
            m5,
            p[KP.P_TA_R, i],
            p[KP.P_TA_L, i],
        )
        if tau_r - tau_r != 0.0 or tau_l - tau_l != 0.0:  # NaN or inf
            status[i] = k
            fail[0, i] = FAIL_TORQUE
            fail[1, i] = tau_r
            fail[2, i] = tau_l
            break
        # 3. actuate (the torque source's clip), record
        u_r = hi if tau_r > hi else (lo if tau_r < lo else tau_r)
        u_l = hi if tau_l > hi else (lo if tau_l < lo else tau_l)
        # an actuator delay of dl steps (wmr.loop): the controller goes on seeing its own
        # command's clip, the wheels get the command of step k - dl (0 before step dl), which
        # is what is recorded and scored as applied
        a_r, a_l = delayed(delay, ring, i, k, u_r, u_l)
        if k % every == 0:
            j = k // every
            d_v = p[KP.P_DV, i]
            d_w = p[KP.P_DW, i]
            if r >= 0:
                record(
                    rec[r],
                    j,
                    t,
                    x,
                    y,
                    th,
                    p[KP.P_V, i],
                    p[KP.P_W, i],
                    tau_r,
                    tau_l,
                    a_r,
                    a_l,
                    d_v,
                    d_w,
                    traj,
                    (x_r, y_r, th_r),
                    (x_e, y_e, th_e),
                    noisy,
                    v,
                    w,
                    base_noise,
                    base_ctrl,
                    n_ctrl,
                    s,
                    i,
                )
            KM.add(
                mt,
                i,
                j,
                n_rec,
                ss,
                fin,
                traj,
                m_v,
                m_w,
                d_v,
                d_w,
                s,
                tau_r,
                tau_l,
                a_r,
                a_l,
                x_e,
                y_e,
                th_e,
                demand,
            )
        if k == n_steps:
            break
        # 4. advance
        p[KP.P_TA_R, i] = u_r
        p[KP.P_TA_L, i] = u_l
        d_v = f1_v = f2_v = d_w = f1_w = f2_w = 0.0
        if shared:
            kk = k - b0
            if on_v:
                d_v = tab[sv, kk, 0]
                f1_v = tab[sv, kk, 1]
                f2_v = tab[sv, kk, 2]
            if on_w:
                d_w = tab[sw, kk, 0]
                f1_w = tab[sw, kk, 1]
                f2_w = tab[sw, kk, 2]
        else:  # the disturbance at the step's end, as KP.step evaluates it
            t1 = (k + 1) * dt
            if on_v:
                d_v, f1_v, f2_v = KP.disturbance(sv, t1, sines, n_sin, polys, n_poly)
            if on_w:
                d_w, f1_w, f2_w = KP.disturbance(sw, t1, sines, n_sin, polys, n_poly)
        if not KP.step_with(
            p,
            q,
            i,
            k,
            dt,
            a_r,
            a_l,
            on_v,
            d_v,
            f1_v,
            f2_v,
            on_w,
            d_w,
            f1_w,
            f2_w,
            ev_step,
            ev_inv,
        ):
            status[i] = k + 1
            fail[0, i] = FAIL_ENVELOPE
            fail[1, i] = p[KP.P_V, i]
            fail[2, i] = p[KP.P_W, i]
            break
