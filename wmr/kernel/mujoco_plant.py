"""The MuJoCo plant, compiled: :meth:`wmr.plants.mujoco.MujocoPlant.step` of one run
(:func:`advance`), its own ``mjModel`` / ``mjData`` stepped through MuJoCo's C functions
(:mod:`wmr.kernel.mjc`), in the single plant's order: the payload events due -> the
``mjMAXVAL`` check of the inputs -> the two motors' ``ctrl`` -> ``mj_step2`` then ``mj_step1``
per substep, the disturbance's exact step mean written into ``xfrc_applied`` along the body
axes between substeps and after the last -> the measurement from ``sensordata`` (the envelope
first; the yaw unwrapped; ``v, omega`` from the velocimeter and gyro or from the wheel
encoders). A run that fails is stopped at that step with what failed (``fail[0]``:
:data:`FAIL_INPUT` with the two inputs, :data:`FAIL_ENVELOPE` with ``v, omega, q_x, q_y,
z``).

The layout of a run's arrays (one column per run): its addresses (``A_*`` rows), integer
parameters (``I_*``), float parameters (``Q_*``) and state (``P_*``), filled by
:class:`wmr.kernel.mujoco_runs.MujocoRuns`. :func:`step_all` is the plant's half of a control
step for every live run, for a controller outside the kernel
(:mod:`wmr.batch.vectorized`); :mod:`wmr.kernel.mujoco_loop` runs whole control steps with
the built-in controller.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numba import prange

from wmr.kernel import plant as KP
from wmr.kernel.jit import njit
from wmr.kernel.mjc import F_FORWARD, F_SETCONST, F_STEP1, F_STEP2, call, doubles
from wmr.plants.base import SPEED_ENVELOPE, YAW_RATE_ENVELOPE

FAIL_ENVELOPE = 2.0  # the state left the envelope
FAIL_INPUT = 3.0  # an actuator input beyond MuJoCo's mjMAXVAL

# -- rows of the addresses (int64): the model, the data, and arrays of the data and model
A_M, A_D, A_SD, A_CTRL, A_XFRC, A_XMAT, A_QPOS, A_QVEL, A_MASS = range(9)
N_A = 9
# -- rows of the integer parameters: sensor addresses, the motors, substeps, flags, sizes
(
    I_POS,  # chassis_pos (x, y, z) in sensordata
    I_QUAT,  # chassis_quat (w, x, y, z)
    I_VEL,  # chassis_vel (forward, lateral, up)
    I_GYRO_Z,  # the gyro's z
    I_WR,  # the wheels' velocity sensors
    I_WL,
    I_NSD,  # len(sensordata)
    I_ACT_R,  # the motors' ctrl indices
    I_ACT_L,
    I_NU,
    I_SUBSTEPS,
    I_BODY,  # 1: v, omega from the velocimeter and gyro; 0: from the encoders
    I_DISTURBED,  # 1: the wrench is rewritten every substep (MujocoPlant._disturbed)
    I_NQ,
    I_NV,
) = range(15)
N_I = 15
# -- rows of the float parameters
Q_H, Q_HALF_R, Q_R_OVER_2R, Q_LO, Q_HI, Q_MASS0 = range(6)
N_Q = 6
# -- rows of the plant's state (the single plant's attributes)
(
    P_X,
    P_Y,
    P_TH,  # unwrapped
    P_YAW,  # the last raw yaw in (-pi, pi]
    P_V,
    P_W,
    P_WR,
    P_WL,
    P_DV,  # d_v, d_w at the current time
    P_DW,
    P_AT_DV,  # (d_v, F1_v, d_w, F1_w) at the start of the next physics step
    P_AT_F1V,
    P_AT_DW,
    P_AT_F1W,
    P_TA_R,  # the torques applied over the last step
    P_TA_L,
    P_EVENT,  # the next payload event's index
) = range(17)
N_P = 17


_V2 = SPEED_ENVELOPE**2  # MujocoPlant's envelope, squared as it compares it
_W2 = YAW_RATE_ENVELOPE**2
_TILT_Q2 = 0.5 * (1.0 - math.cos(math.radians(60.0)))  # MujocoPlant.TILT_ENVELOPE_DEG
_FLOOR_Z = -0.5  # MujocoPlant.FLOOR_ENVELOPE_Z [m]
_U2 = mujoco.mjMAXVAL**2
_PI = math.pi
_TWO_PI = 2.0 * math.pi


@njit(inline="always")
def unwrap(a: float) -> float:
    """``math.remainder(a, 2 pi)`` for ``|a| <= 2 pi`` (a difference of two yaws in
    ``[-pi, pi]``), exactly: ``a`` itself up to ``pi`` in magnitude (a tie rounds to the even
    quotient 0), else ``a -+ 2 pi``, which is exact (Sterbenz: ``pi <= |a| <= 2 pi``); a zero
    result has the sign of ``a``, as IEEE's remainder gives it."""
    if a > _PI:
        r = a - _TWO_PI
    elif a < -_PI:
        r = a + _TWO_PI
    else:
        return a
    return r if r != 0.0 else 0.0 * a


@njit(inline="always")
def _channel(on, row, t, sines, n_sin, polys, n_poly):
    if on:
        d, f1, _ = KP.disturbance(row, t, sines, n_sin, polys, n_poly)
        return d, f1
    return 0.0, 0.0


@njit(inline="always")
def _apply(mp, i, t, h, on_v, sv, on_w, sw, sines, n_sin, polys, n_poly, xmat, xfrc) -> None:
    """MujocoPlant._apply_disturbance(t): the wrench of the physics step from ``t``, the exact
    step mean of the disturbance along the body axes; ``d_v, d_w`` at ``t`` become current."""
    t1 = t + h
    d_v1, f1_v = _channel(on_v, sv, t1, sines, n_sin, polys, n_poly)
    d_w1, f1_w = _channel(on_w, sw, t1, sines, n_sin, polys, n_poly)
    mp[P_DV, i] = mp[P_AT_DV, i]
    f0v = mp[P_AT_F1V, i]
    mp[P_DW, i] = mp[P_AT_DW, i]
    f0w = mp[P_AT_F1W, i]
    mp[P_AT_DV, i] = d_v1
    mp[P_AT_F1V, i] = f1_v
    mp[P_AT_DW, i] = d_w1
    mp[P_AT_F1W, i] = f1_w
    mean_v = (f1_v - f0v) / h
    mean_w = (f1_w - f0w) / h
    xfrc[0] = -mean_v * xmat[0]  # the heading: xmat's column 0, the body z: its column 2
    xfrc[1] = -mean_v * xmat[3]
    xfrc[2] = -mean_v * xmat[6]
    xfrc[3] = -mean_w * xmat[2]
    xfrc[4] = -mean_w * xmat[5]
    xfrc[5] = -mean_w * xmat[8]


@njit(inline="always")
def advance(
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
) -> bool:
    """:meth:`wmr.plants.mujoco.MujocoPlant.step` of run ``i`` over control step ``k``
    with the actuator inputs ``u_r, u_l``: the payload events due, the inputs' check, the
    substeps with the disturbance between them, the measurement. False: the run failed here
    (``status``, ``fail`` say how)."""
    m = adr[A_M, i]
    d = adr[A_D, i]
    sd = doubles(adr[A_SD, i], mi[I_NSD, i])
    ctrl = doubles(adr[A_CTRL, i], mi[I_NU, i])
    xfrc = doubles(adr[A_XFRC, i], 6)
    xmat = doubles(adr[A_XMAT, i], 9)
    nq = mi[I_NQ, i]
    nv = mi[I_NV, i]
    h = mq[Q_H, i]
    sv = sig[0, i]
    sw = sig[1, i]
    on_v = KP.active(sv, n_sin, n_poly)
    on_w = KP.active(sw, n_sin, n_poly)
    e = int(mp[P_EVENT, i])
    while e < ev_step.shape[1] and ev_step[i, e] >= 0 and k >= ev_step[i, e]:
        # MujocoPlant._add_mass: the chassis heavier, MuJoCo's constants redone, the state
        # kept (mj_setConst resets qpos), the forward pass redone
        qpos = doubles(adr[A_QPOS, i], nq)
        qvel = doubles(adr[A_QVEL, i], nv)
        doubles(adr[A_MASS, i], 1)[0] = mq[Q_MASS0, i] + ev_payload[i, e]
        for a in range(nq):
            scratch[i, a] = qpos[a]
        for a in range(nv):
            scratch[i, nq + a] = qvel[a]
        call(fn[F_SETCONST], m, d)
        for a in range(nq):
            qpos[a] = scratch[i, a]
        for a in range(nv):
            qvel[a] = scratch[i, nq + a]
        call(fn[F_FORWARD], m, d)
        e += 1
    mp[P_EVENT, i] = e
    if not (u_r * u_r <= _U2 and u_l * u_l <= _U2):
        status[i] = k
        fail[0, i] = FAIL_INPUT
        fail[1, i] = u_r
        fail[2, i] = u_l
        return False
    mp[P_TA_R, i] = u_r
    mp[P_TA_L, i] = u_l
    ctrl[mi[I_ACT_R, i]] = u_r
    ctrl[mi[I_ACT_L, i]] = u_l
    # mj_step2 then mj_step1: integrate with the forward quantities of the current state,
    # then kinematics and sensors at the new one (the measurement is of t_{k+1})
    step1 = fn[F_STEP1]
    step2 = fn[F_STEP2]
    call(step2, m, d)
    call(step1, m, d)
    disturbed = mi[I_DISTURBED, i] != 0
    n_sub = mi[I_SUBSTEPS, i]
    k_sub = k * n_sub
    for jj in range(1, n_sub):
        if disturbed:
            _apply(
                mp,
                i,
                (k_sub + jj) * h,
                h,
                on_v,
                sv,
                on_w,
                sw,
                sines,
                n_sin,
                polys,
                n_poly,
                xmat,
                xfrc,
            )
        call(step2, m, d)
        call(step1, m, d)
    if disturbed:
        _apply(mp, i, (k + 1) * dt, h, on_v, sv, on_w, sw, sines, n_sin, polys, n_poly, xmat, xfrc)
    # MujocoPlant._measure: the envelope first (NaN fails every comparison)
    ip = mi[I_POS, i]
    iq = mi[I_QUAT, i]
    z = sd[ip + 2]
    qw = sd[iq]
    qx = sd[iq + 1]
    qy = sd[iq + 2]
    qz = sd[iq + 3]
    vb = sd[mi[I_VEL, i]]
    wb = sd[mi[I_GYRO_Z, i]]
    if not (vb * vb <= _V2 and wb * wb <= _W2 and qx * qx + qy * qy <= _TILT_Q2 and z >= _FLOOR_Z):
        status[i] = k + 1
        fail[0, i] = FAIL_ENVELOPE
        fail[1, i] = vb
        fail[2, i] = wb
        fail[3, i] = qx
        fail[4, i] = qy
        fail[5, i] = z
        return False
    mp[P_X, i] = sd[ip]
    mp[P_Y, i] = sd[ip + 1]
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    mp[P_TH, i] += unwrap(yaw - mp[P_YAW, i])
    mp[P_YAW, i] = yaw
    wr = sd[mi[I_WR, i]]
    wl = sd[mi[I_WL, i]]
    mp[P_WR, i] = wr
    mp[P_WL, i] = wl
    if mi[I_BODY, i] != 0:
        mp[P_V, i] = vb
        mp[P_W, i] = wb
    else:  # wheel-encoder odometry
        mp[P_V, i] = mq[Q_HALF_R, i] * (wr + wl)
        mp[P_W, i] = mq[Q_R_OVER_2R, i] * (wr - wl)
    return True


@njit(parallel=True)
def step_all(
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
) -> None:
    """Control step ``k`` of every live run with the inputs ``u_r[i], u_l[i]`` (:func:`advance`),
    on numba's threads: the plant's half of a step whose controller runs outside the kernel."""
    for i in prange(mp.shape[1]):
        if status[i] < 0:
            _step_one(
                np.int64(i),
                k,
                dt,
                u_r[i],
                u_l[i],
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
            )


@njit
def _step_one(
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
) -> None:
    """:func:`advance` of run ``i`` in a function of its own: inlined into the ``prange``,
    numba's parallel passes take the writes through :func:`wmr.kernel.mjc.doubles` (arrays
    made inside the loop) for dead code and drop them (measured: ``ctrl`` never written)."""
    advance(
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
    )


@njit
def raw_into(out, adr, mi) -> None:
    """Every run's raw readings (:attr:`~wmr.plants.mujoco.MujocoPlant.RAW_SIGNALS`) into the
    rows of ``out``, from its sensors now."""
    for i in range(out.shape[1]):
        sd = doubles(adr[A_SD, i], mi[I_NSD, i])
        iv = mi[I_VEL, i]
        out[0, i] = sd[mi[I_WR, i]]
        out[1, i] = sd[mi[I_WL, i]]
        out[2, i] = sd[iv]
        out[3, i] = sd[mi[I_GYRO_Z, i]]
        out[4, i] = sd[iv + 1]
        out[5, i] = sd[mi[I_POS, i] + 2]
