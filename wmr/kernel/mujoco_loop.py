"""The closed loop on MuJoCo, compiled: control steps of every live run with the built-in
controller, each run's plant stepped by :func:`wmr.kernel.mujoco_plant.advance`, runs in
parallel on numba's threads (independent simulations: the order changes nothing).

Per control step the protocol of :mod:`wmr.loop` with the built-in controller (as in
:mod:`wmr.kernel.loop`): measure (the plant's state plus the pre-drawn noise; the reference;
the pose error) -> the controller -> the finite-torque check (:data:`FAIL_TORQUE`) -> the
torque source's clip (an actuator delay is the model's own buffers') -> record -> the plant's
step. MuJoCo's warning counters are read by the
caller between calls (:meth:`wmr.plants.mujoco.MujocoPlant.poll`).

Recorded rows: :mod:`wmr.kernel.loop`'s, then the plant's raw readings
(:attr:`~wmr.plants.mujoco.MujocoPlant.RAW_SIGNALS`); the online metrics add the two slip
sums of squares (rows from :data:`M_SLIP` of ``mt``).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from wmr.kernel import metrics as KM
from wmr.kernel.controller import control
from wmr.kernel.jit import njit
from wmr.kernel.mjc import doubles
from wmr.kernel.mujoco_plant import (
    A_SD,
    I_GYRO_Z,
    I_NSD,
    I_POS,
    I_VEL,
    I_WL,
    I_WR,
    P_DV,
    P_DW,
    P_TA_L,
    P_TA_R,
    P_TH,
    P_V,
    P_W,
    P_X,
    P_Y,
    Q_HALF_R,
    Q_HI,
    Q_LO,
    Q_R_OVER_2R,
    advance,
)
from wmr.kernel.step import delayed, record, reference

FAIL_TORQUE = 1.0  # a non-finite wheel torque from the controller

#: Rows of ``mt`` after :data:`wmr.kernel.metrics.N_M`: the sums of squares of the slip
#: ``(v, omega)``, then their open block's (summed in :mod:`wmr.kernel.metrics`' blocks).
M_SLIP = KM.N_M
N_M = KM.N_M + 4


@njit(parallel=True)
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
    ref,
    rtab,
    delay,
    ring,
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
    fn,
    adr,
    mi,
    mq,
    mp,
    sig,
    sines,
    n_sin,
    polys,
    n_poly,
    ev_step,
    ev_payload,
    scratch,
) -> None:
    """Control steps ``k0 .. min(k1, n_steps + 1) - 1`` of every live run (``status < 0``);
    ``noise[i, k - k0]``: run i's ``(v, omega)`` noise at step k (read when ``noisy``);
    ``fn``: :func:`wmr.kernel.mjc.entry_points`."""
    base_noise = 18 if traj else 12
    base_ctrl = base_noise + (2 if noisy else 0)
    n_ctrl = 14 if demand else 12
    for i in prange(c.shape[1]):
        if status[i] < 0:
            _run_one(
                np.int64(i),  # the prange index is unsigned: one signature, one compile
                k0,
                min(k1, n_steps + 1),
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
                ref,
                rtab,
                delay,
                ring,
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
                fn,
                adr,
                mi,
                mq,
                mp,
                sig,
                sines,
                n_sin,
                polys,
                n_poly,
                ev_step,
                ev_payload,
                scratch,
                base_noise,
                base_ctrl,
                n_ctrl,
            )


@njit
def _run_one(
    i,
    k0,
    k_end,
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
    ref,
    rtab,
    delay,
    ring,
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
    fn,
    adr,
    mi,
    mq,
    mp,
    sig,
    sines,
    n_sin,
    polys,
    n_poly,
    ev_step,
    ev_payload,
    scratch,
    base_noise,
    base_ctrl,
    n_ctrl,
) -> None:
    """Steps ``k0 .. k_end - 1`` of live run ``i`` (:func:`run`)."""
    sd = doubles(adr[A_SD, i], mi[I_NSD, i])
    ip = mi[I_POS, i]
    iv = mi[I_VEL, i]
    ig = mi[I_GYRO_Z, i]
    iwr = mi[I_WR, i]
    iwl = mi[I_WL, i]
    half_r = mq[Q_HALF_R, i]
    r_over_2r = mq[Q_R_OVER_2R, i]
    lo = mq[Q_LO, i]
    hi = mq[Q_HI, i]
    r = rec_row[i]
    m_v = m_nom[0, i]
    m_w = m_nom[1, i]
    for k in range(k0, k_end):
        # 1. measure
        t = k * dt
        v = mp[P_V, i]
        w = mp[P_W, i]
        if noisy:
            v += noise[i, k - k0, 0]
            w += noise[i, k - k0, 1]
        x = mp[P_X, i]
        y = mp[P_Y, i]
        th = mp[P_TH, i]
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
            mp[P_TA_R, i],
            mp[P_TA_L, i],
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
        # an actuator delay of dl steps (wmr.loop): MuJoCo's own history buffers delay the
        # input (the plant is given today's), the command of step k - dl (0 before step dl)
        # is what is recorded and scored as applied
        a_r, a_l = delayed(delay, ring, i, k, u_r, u_l)
        if k % every == 0:
            j = k // every
            d_v = mp[P_DV, i]
            d_w = mp[P_DW, i]
            wr = sd[iwr]
            wl = sd[iwl]
            vb = sd[iv]
            wb = sd[ig]
            if r >= 0:
                out = rec[r]
                record(
                    out,
                    j,
                    t,
                    x,
                    y,
                    th,
                    mp[P_V, i],
                    mp[P_W, i],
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
                raw = base_ctrl + n_ctrl  # MujocoPlant.RAW_SIGNALS
                out[raw, j] = wr
                out[raw + 1, j] = wl
                out[raw + 2, j] = vb
                out[raw + 3, j] = wb
                out[raw + 4, j] = sd[iv + 1]
                out[raw + 5, j] = sd[ip + 2]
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
            slip_v = vb - half_r * (wr + wl)  # body - encoder odometry (MujocoPlant.finalize)
            slip_w = wb - r_over_2r * (wr - wl)
            mt[M_SLIP + 2, i] += slip_v * slip_v
            mt[M_SLIP + 3, i] += slip_w * slip_w
            if mt[KM.M_IN_BLOCK, i] == 0.0:  # KM.add closed its block: the slip's joins too
                mt[M_SLIP, i] += mt[M_SLIP + 2, i]
                mt[M_SLIP + 1, i] += mt[M_SLIP + 3, i]
                mt[M_SLIP + 2, i] = 0.0
                mt[M_SLIP + 3, i] = 0.0
        if k == n_steps:
            break
        # 4. advance (MujocoPlant.step)
        if not advance(
            i,
            k,
            dt,
            u_r,
            u_l,
            fn,
            adr,
            mi,
            mq,
            mp,
            sig,
            sines,
            n_sin,
            polys,
            n_poly,
            ev_step,
            ev_payload,
            scratch,
            status,
            fail,
        ):
            break
