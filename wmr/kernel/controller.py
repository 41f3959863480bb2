"""The paper's controller, compiled: eq. 22 with its observer per channel, the tracking laws
of trajectory mode and the saturation-aware variants, for run ``i`` of the parameter array
``c`` and the state array ``s`` (one row per quantity, one column per run).

The formulas are those of :class:`wmr.control.paper_controller.PaperController` (``"none"``),
:func:`wmr.control.anti_windup.build` (``"conditional"``, ``"back-calculation"``), the
observers of :mod:`wmr.control.observers` and the laws of :mod:`wmr.control.laws`: the same
operations in the same order, so a run is its scalar controller bit for bit
(tests/test_kernel_controller.py). The torque source's limits are constants (a DC motor's
speed-dependent range stays on the Python path).

The first rows of ``s`` are the recorded signals, in the order of
:data:`wmr.control.paper_controller.SIGNALS` and then
:data:`wmr.control.anti_windup.DEMAND_SIGNALS`; the rows of each array are named below.
"""

from __future__ import annotations

import math

from wmr.kernel.geometry import sinc
from wmr.kernel.jit import njit

# -- structure codes (shared by a batch)
OBS_NONE, OBS_DOB, OBS_TDE, OBS_ESO = 0, 1, 2, 3
OBSERVER_CODES = {"none": OBS_NONE, "dob": OBS_DOB, "tde": OBS_TDE, "eso": OBS_ESO}
LAW_PAPER, LAW_KANAYAMA = 0, 1
LAW_CODES = {"paper": LAW_PAPER, "kanayama": LAW_KANAYAMA}
AW_NONE, AW_CONDITIONAL, AW_BACK = 0, 1, 2
ANTI_WINDUP_CODES = {"none": AW_NONE, "conditional": AW_CONDITIONAL, "back-calculation": AW_BACK}

# -- rows of the parameter array c
(
    C_HALF_DT,
    C_INV_DT,
    C_DT,
    C_KP_V,
    C_KP_W,
    C_KD_V,
    C_KD_W,
    C_HALF_R,  # r / 2 of the nominal robot [m]
    C_INV_BIG_R,  # 1 / R [1/m]
    C_INV_R,  # 1 / r [1/m]
    C_BIG_R_OVER_R,  # R / r
    C_BC_V,  # back-calculation's 1 / (kp T_t) per channel
    C_BC_W,
    C_LO,  # the torque source's limits [N m]
    C_HI,
    C_SCALE,  # allocation "scale": 1.0, "per-wheel": 0.0
    C_K1,  # law gains: paper rho1 2/pi, rho2, rho3 2/pi; Kanayama Kx, Ky, Kth
    C_K2,
    C_K3,
) = range(19)
C_OBS_V = 19  # 8 rows per channel: dob (a, 1 - a, g m), tde (m / dt), eso (Phi, Gamma)
C_OBS_W = 27
N_C = 35

# -- rows of the state array s: the recorded signals first
(
    S_V_D,
    S_W_D,
    S_RATE_V,
    S_RATE_W,
    S_E_V,
    S_DE_V,
    S_E_W,
    S_DE_W,
    S_TAU_V,
    S_TAU_W,
    S_DH_V,
    S_DH_W,
    S_T_R,  # eq. 22's wheel torques before the limit (the aware variants' demand)
    S_T_L,
    S_DE_V_PREV,
    S_DE_W_PREV,
    S_VD_PREV,
    S_WD_PREV,
    S_CMD_R,  # the command sent last step [N m]
    S_CMD_L,
    S_LIMITED,  # 1.0 when the fit changed last step's demand
    S_OBS_V,  # two rows per channel: dob xi; eso z1, z2
    S_OBS_V2,
    S_OBS_W,
    S_OBS_W2,
) = range(25)
N_S = 25
N_SIGNALS = 12  # rows 0..11: PaperController.SIGNALS; 12, 13: the demand


@njit(inline="always")
def obs_reset(obs: int, c, s, i: int, co: int, so: int, de0: float) -> float:
    """The observer's reset at the first sample ``e'(0) = de0`` and its first estimate."""
    if obs == OBS_DOB:
        gm = c[co + 2, i]
        s[so, i] = gm * de0
        return s[so, i] - gm * de0
    if obs == OBS_ESO:
        s[so, i] = de0
        s[so + 1, i] = 0.0
        return s[so + 1, i]
    return 0.0


@njit(inline="always")
def obs_step(obs: int, c, s, i: int, co: int, so: int, tau, de_prev, de) -> float:
    """:meth:`wmr.api.Observer.step`: the update over the step just taken (channel force
    ``tau`` held, ``e'`` from ``de_prev``) and the estimate at the new sample ``de``."""
    if obs == OBS_DOB:
        gm = c[co + 2, i]
        xi = c[co, i] * s[so, i] + c[co + 1, i] * (tau + gm * de_prev)
        s[so, i] = xi
        return xi - gm * de
    if obs == OBS_TDE:
        return tau - c[co, i] * (de - de_prev)
    if obs == OBS_ESO:  # update(tau, de_prev), then estimate: z2
        z1 = s[so, i]
        z2 = s[so + 1, i]
        s[so, i] = c[co, i] * z1 + c[co + 1, i] * z2 + c[co + 4, i] * tau + c[co + 5, i] * de_prev
        z2n = c[co + 2, i] * z1 + c[co + 3, i] * z2 + c[co + 6, i] * tau + c[co + 7, i] * de_prev
        s[so + 1, i] = z2n
        return z2n
    return 0.0


@njit(inline="always")
def tracking_law(law: int, c, i: int, x_e, y_e, th_e, v_r, w_r):
    """Eqs. 34-35 (``law`` paper) or Kanayama's law: ``(v_c, w_c)`` [m/s, rad/s]."""
    if law == LAW_PAPER:
        v_c = v_r * math.cos(th_e) + c[C_K1, i] * math.atan(x_e)
        w_c = (
            w_r
            + c[C_K2, i] * v_r * y_e / (1.0 + x_e * x_e + y_e * y_e) * sinc(th_e)
            + c[C_K3, i] * math.atan(th_e)
        )
        return v_c, w_c
    return (
        v_r * math.cos(th_e) + c[C_K1, i] * x_e,
        w_r + v_r * (c[C_K2, i] * y_e + c[C_K3, i] * math.sin(th_e)),
    )


@njit(inline="always")
def fit(t_r, t_l, lo, hi, scale: bool):
    """:func:`wmr.control.anti_windup.fit` with one range ``[lo, hi]`` for both wheels."""
    if scale:
        s = 1.0
        if lo < 0.0 and hi > 0.0:
            for t in (t_r, t_l):
                if t > hi:
                    f = hi / t
                elif t < lo:
                    f = lo / t
                else:
                    continue
                if f < s:
                    s = f
        t_r *= s
        t_l *= s
    t_r = hi if t_r > hi else (lo if t_r < lo else t_r)
    t_l = hi if t_l > hi else (lo if t_l < lo else t_l)
    return t_r, t_l


@njit(inline="always")
def control(obs, law, aw, traj, first, c, s, i, v, w, m1, m2, m3, m4, m5, ta_r, ta_l):
    """One control step of run ``i``: the wheel torques ``(tau_r, tau_l)`` [N m] to send.

    ``v, w``: the measured velocities; velocity mode ``m1..m4`` = ``v_ref, omega_ref`` and
    their rates (``m5`` unused), trajectory mode ``m1..m5`` = ``x_e, y_e, theta_e, v_r,
    omega_r``; ``ta_r, ta_l``: the torques applied over the step just taken; ``first``: step
    0 (the states restart)."""
    if traj:
        v_d, w_d = tracking_law(law, c, i, m1, m2, m3, m4, m5)
        if first:
            vd_prev, wd_prev = v_d, w_d
        else:
            vd_prev, wd_prev = s[S_VD_PREV, i], s[S_WD_PREV, i]
        inv_dt = c[C_INV_DT, i]
        rate_v = (v_d - vd_prev) * inv_dt
        rate_w = (w_d - wd_prev) * inv_dt
        s[S_VD_PREV, i] = v_d
        s[S_WD_PREV, i] = w_d
    else:
        v_d, w_d, rate_v, rate_w = m1, m2, m3, m4
    de_v = v - v_d
    de_w = w - w_d
    if first:
        e_v = e_w = 0.0
        dh_v = obs_reset(obs, c, s, i, C_OBS_V, S_OBS_V, de_v)
        dh_w = obs_reset(obs, c, s, i, C_OBS_W, S_OBS_W, de_w)
    else:
        e_v, e_w = s[S_E_V, i], s[S_E_W, i]
        de_v_prev, de_w_prev = s[S_DE_V_PREV, i], s[S_DE_W_PREV, i]
        tau_v, tau_w = s[S_TAU_V, i], s[S_TAU_W, i]
        half_dt = c[C_HALF_DT, i]
        if aw == AW_NONE or (
            s[S_LIMITED, i] == 0.0 and ta_r == s[S_CMD_R, i] and ta_l == s[S_CMD_L, i]
        ):  # eq. 22 exactly (for the aware variants: nothing was limited over the step)
            e_v += half_dt * (de_v_prev + de_v)
            e_w += half_dt * (de_w_prev + de_w)
            dh_v = obs_step(obs, c, s, i, C_OBS_V, S_OBS_V, tau_v, de_v_prev, de_v)
            dh_w = obs_step(obs, c, s, i, C_OBS_W, S_OBS_W, tau_w, de_w_prev, de_w)
        else:
            fa_v = (ta_r + ta_l) * c[C_INV_R, i]  # the channel forces applied over it
            fa_w = (ta_r - ta_l) * c[C_BIG_R_OVER_R, i]
            inc_v = half_dt * (de_v_prev + de_v)
            inc_w = half_dt * (de_w_prev + de_w)
            x_v = tau_v - fa_v
            x_w = tau_w - fa_w
            if aw == AW_BACK:
                dt = c[C_DT, i]
                e_v += inc_v + dt * x_v * c[C_BC_V, i]
                e_w += inc_w + dt * x_w * c[C_BC_W, i]
            else:
                if x_v * inc_v >= 0.0:
                    e_v += inc_v
                if x_w * inc_w >= 0.0:
                    e_w += inc_w
            dh_v = obs_step(obs, c, s, i, C_OBS_V, S_OBS_V, fa_v, de_v_prev, de_v)
            dh_w = obs_step(obs, c, s, i, C_OBS_W, S_OBS_W, fa_w, de_w_prev, de_w)
    tau_v = dh_v - (c[C_KP_V, i] * e_v + c[C_KD_V, i] * de_v)  # eq. 22
    tau_w = dh_w - (c[C_KP_W, i] * e_w + c[C_KD_W, i] * de_w)
    half_r = c[C_HALF_R, i]
    inv_big_r = c[C_INV_BIG_R, i]
    t_r = half_r * (tau_v + tau_w * inv_big_r)
    t_l = half_r * (tau_v - tau_w * inv_big_r)
    s[S_V_D, i] = v_d
    s[S_W_D, i] = w_d
    s[S_RATE_V, i] = rate_v
    s[S_RATE_W, i] = rate_w
    s[S_E_V, i] = e_v
    s[S_DE_V, i] = de_v
    s[S_E_W, i] = e_w
    s[S_DE_W, i] = de_w
    s[S_TAU_V, i] = tau_v
    s[S_TAU_W, i] = tau_w
    s[S_DH_V, i] = dh_v
    s[S_DH_W, i] = dh_w
    s[S_T_R, i] = t_r
    s[S_T_L, i] = t_l
    s[S_DE_V_PREV, i] = de_v
    s[S_DE_W_PREV, i] = de_w
    if aw != AW_NONE:
        lo, hi = c[C_LO, i], c[C_HI, i]
        if lo <= t_r <= hi and lo <= t_l <= hi:
            s[S_LIMITED, i] = 0.0
        else:
            s[S_LIMITED, i] = 1.0
            t_r, t_l = fit(t_r, t_l, lo, hi, c[C_SCALE, i] != 0.0)
    s[S_CMD_R, i] = t_r
    s[S_CMD_L, i] = t_l
    return t_r, t_l
