"""The saturation-aware variant of the paper's controller (``[controller] anti_windup``).

Eq. 22 with the observer fed the *commanded* torque is unstable under saturation (docs/design.md
"Saturation and the observer"): with ``m e'' = tau_a - delta`` the estimate obeys ``delta_hat' =
gamma (tau - tau_a
+ delta - delta_hat)``, an integrator of the PD error for as long as the motor clips, and the
integral state ``e`` winds up beside it. The aware variants (``"conditional"``,
``"back-calculation"``) change three things, per control step:

1. **Limit where the hardware does.** Eq. 22's wheel torques (the *demand*) are fitted into
   what the actuator can apply at the measured wheel speeds, ``actuator.torque_range(w)``
   (a DC motor's range shrinks with speed): ``allocation = "scale"`` multiplies both wheels by
   the one largest factor in (0, 1] that fits (the direction of ``(tau_v, tau_w)`` is kept,
   so the heading command keeps its sign and share), ``"per-wheel"`` clips each wheel alone
   (more of the torque is used, but the ``(tau_v, tau_w)`` direction rotates). The command is
   what is sent, so the actuator has nothing left to clip.
2. **Feed the observer the applied torque.** After a step on which a wheel was limited, the
   observer's update takes the channel forces the actuators applied, ``tau_v,a = (tau_r,a +
   tau_l,a) / r``, ``tau_w,a = R (tau_r,a - tau_l,a) / r`` (from ``m.tau_r_applied``,
   ``m.tau_l_applied``): ``xi+ = a xi + (1 - a) (tau_a + g m e')``, so ``delta_hat`` stays an
   estimate of the lumped disturbance. After an unlimited step it takes the channel demand
   itself, which is then the applied torque exactly: a run whose limit never binds is
   bit-identical to ``"none"``.
3. **Stop the integral from winding up** (per channel, over a limited step; ``tau`` the demand,
   ``tau_a`` the applied channel force, ``de`` the trapezoidal increment of ``e``):
   ``"conditional"`` drops the increment when it would drive the demand further past the
   limit (the demand moves by ``-kp de``: dropped when ``(tau - tau_a) de < 0``);
   ``"back-calculation"`` bleeds ``e`` so that the demand returns to the limit with the
   tracking time ``T_t``: ``e+ = e + de + dt (tau - tau_a) / (kp T_t)``. With eq. 22's
   ``tau = delta_hat - kp e - kd e'`` the integral action is ``-kp e``, hence this sign (the
   textbook ``+ (tau_a - tau) / T_t`` is written for the action itself, Astrom and Murray,
   Feedback Systems, sec. 11.3). ``T_t = kd / kp`` per channel, the integral time of the PI
   law eq. 22 is in ``e'`` (Astrom's rule ``T_t = T_i`` for a PI law), so the bleed gain is
   ``1 / (kp T_t) = 1 / kd``; ``T_t`` is at least ``dt`` (``kd = 0``: the demand is put back
   on the limit in one step), and ``kp = 0`` has no integral action to bleed.

The closures are built once per run (:func:`build`): plain floats in closure cells, the torque
source's limits as constants, no attribute lookups on the hot path.
"""

from __future__ import annotations

#: Signals the aware variants record beside the paper controller's: eq. 22's wheel torques
#: before the limit [N m] (the trace's ``tau_r``, ``tau_l`` are what was sent).
DEMAND_SIGNALS = ("tau_r_demand", "tau_l_demand")


def bleed_gain(kp: float, kd: float, dt: float) -> float:
    """Back-calculation's ``1 / (kp T_t)`` [1 / (N s) or 1 / (N m s)] with ``T_t = max(kd /
    kp, dt)`` [s]: ``1 / kd`` for the usual gains; 0 for ``kp = 0`` (no integral action)."""
    if kp <= 0.0:
        return 0.0
    if kd >= kp * dt:
        return 1.0 / kd  # T_t = kd / kp
    return 1.0 / (kp * dt)  # T_t = dt


def fit(
    t_r: float, t_l: float, lo_r: float, hi_r: float, lo_l: float, hi_l: float, scale: bool
) -> tuple[float, float]:
    """Wheel torques ``(t_r, t_l)`` [N m] fitted into ``[lo, hi]`` per wheel: by one common
    factor in (0, 1] (``scale``) or per wheel. A range that excludes zero (a wheel driven past
    the DC motor's no-load speed) no factor can reach: that wheel is clipped alone and left out
    of the common factor, which would otherwise be 0 and take the other wheel's torque too."""
    if scale:
        s = 1.0
        for t, lo, hi in ((t_r, lo_r, hi_r), (t_l, lo_l, hi_l)):
            if lo >= 0.0 or hi <= 0.0:
                continue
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
    t_r = hi_r if t_r > hi_r else (lo_r if t_r < lo_r else t_r)
    t_l = hi_l if t_l > hi_l else (lo_l if t_l < lo_l else t_l)
    return t_r, t_l


def build(ctl, m, arrays):
    """``(compute, record)`` of one run of the aware variant of ``ctl`` (a
    :class:`wmr.control.paper_controller.PaperController`) from its first measurement ``m``;
    ``arrays``: the bound memoryviews of ``ctl.signals`` (or None)."""
    from wmr.control.observers import fused_step

    sc, robot = ctl.scenario, ctl.robot
    back = sc.controller.anti_windup == "back-calculation"
    scale = sc.controller.allocation == "scale"
    dt = ctl.dt
    half_dt = 0.5 * dt
    inv_dt = 1.0 / dt
    kp_v, kp_w = sc.gains.kp
    kd_v, kd_w = sc.gains.kd
    bc_v = bleed_gain(kp_v, kd_v, dt)  # 1 / (kp T_t), T_t = kd / kp
    bc_w = bleed_gain(kp_w, kd_w, dt)
    half_r = 0.5 * robot.r
    inv_R = 1.0 / robot.R
    inv_r = 1.0 / robot.r
    R_over_r = robot.R / robot.r
    obs_v, obs_w = ctl.observers
    est_v, step_v = obs_v.estimate, fused_step(obs_v)
    est_w, step_w = obs_w.estimate, fused_step(obs_w)
    law = ctl.law
    traj = law is not None
    act = m.actuator
    inf = float("inf")
    if act is None:  # no actuator model: nothing to fit into
        const, lo_c, hi_c, rng = True, -inf, inf, None
    elif act.kind == "torque":  # constant limits: inlined
        const, rng = True, None
        lo_c, hi_c = act.torque_range(0.0)
    else:
        const, lo_c, hi_c, rng = False, -inf, inf, act.range_at
    e_v = e_w = 0.0
    de_v = de_w = de_v_prev = de_w_prev = 0.0
    vd_prev = wd_prev = 0.0
    v_d = w_d = rate_v = rate_w = tau_v = tau_w = dh_v = dh_w = 0.0
    t_r = t_l = cmd_r = cmd_l = 0.0
    limited = False
    first = True

    # The command and e' below are PaperController.reset's compute, written out again on
    # purpose: both are per-step closures, and a shared helper would cost a call per step on
    # the default path (tests/test_saturation.py holds the two bit for bit equal while unlimited)
    def compute(m):
        nonlocal e_v, e_w, de_v, de_w, de_v_prev, de_w_prev, vd_prev, wd_prev, first
        nonlocal v_d, w_d, rate_v, rate_w, tau_v, tau_w, dh_v, dh_w, t_r, t_l, cmd_r, cmd_l
        nonlocal limited
        if traj:
            v_d, w_d = law(m.x_e, m.y_e, m.theta_e, m.v_r, m.omega_r)
            if first:
                vd_prev, wd_prev = v_d, w_d
            rate_v = (v_d - vd_prev) * inv_dt
            rate_w = (w_d - wd_prev) * inv_dt
            vd_prev, wd_prev = v_d, w_d
        else:
            v_d = m.v_ref
            w_d = m.omega_ref
            rate_v = m.v_ref_rate
            rate_w = m.omega_ref_rate
        de_v = m.v - v_d
        de_w = m.omega - w_d
        if first:
            obs_v.reset(de_v)
            obs_w.reset(de_w)
            first = False
            dh_v = est_v(de_v)
            dh_w = est_w(de_w)
        else:
            ta_r = m.tau_r_applied
            ta_l = m.tau_l_applied
            if not limited and ta_r == cmd_r and ta_l == cmd_l:
                # nothing was limited over the step just taken: eq. 22 as "none" does it
                e_v += half_dt * (de_v_prev + de_v)
                e_w += half_dt * (de_w_prev + de_w)
                dh_v = step_v(tau_v, de_v_prev, de_v)
                dh_w = step_w(tau_w, de_w_prev, de_w)
            else:
                fa_v = (ta_r + ta_l) * inv_r  # the channel forces applied over it
                fa_w = (ta_r - ta_l) * R_over_r
                inc_v = half_dt * (de_v_prev + de_v)
                inc_w = half_dt * (de_w_prev + de_w)
                x_v = tau_v - fa_v  # demand beyond what was applied
                x_w = tau_w - fa_w
                if back:
                    e_v += inc_v + dt * x_v * bc_v
                    e_w += inc_w + dt * x_w * bc_w
                else:  # conditional: drop an increment that drives further past the limit
                    if x_v * inc_v >= 0.0:
                        e_v += inc_v
                    if x_w * inc_w >= 0.0:
                        e_w += inc_w
                dh_v = step_v(fa_v, de_v_prev, de_v)
                dh_w = step_w(fa_w, de_w_prev, de_w)
        de_v_prev = de_v
        de_w_prev = de_w
        tau_v = dh_v - (kp_v * e_v + kd_v * de_v)  # eq. 22: the demand
        tau_w = dh_w - (kp_w * e_w + kd_w * de_w)
        t_r = half_r * (tau_v + tau_w * inv_R)
        t_l = half_r * (tau_v - tau_w * inv_R)
        if const:
            lo_r = lo_l = lo_c
            hi_r = hi_l = hi_c
        else:
            lo_r, hi_r = rng(m.wheel_speed_r)
            lo_l, hi_l = rng(m.wheel_speed_l)
        if lo_r <= t_r <= hi_r and lo_l <= t_l <= hi_l:
            limited = False
            cmd_r = t_r
            cmd_l = t_l
        else:
            limited = True
            cmd_r, cmd_l = fit(t_r, t_l, lo_r, hi_r, lo_l, hi_l, scale)
        return cmd_r, cmd_l

    if arrays is not None:
        (a_vr, a_wr, a_rv, a_rw, a_ev, a_dev, a_ew, a_dew, a_tv, a_tw, a_dhv, a_dhw, a_dr, a_dl) = (
            arrays
        )

        def record(j: int) -> None:
            a_vr[j] = v_d
            a_wr[j] = w_d
            a_rv[j] = rate_v
            a_rw[j] = rate_w
            a_ev[j] = e_v
            a_dev[j] = de_v
            a_ew[j] = e_w
            a_dew[j] = de_w
            a_tv[j] = tau_v
            a_tw[j] = tau_w
            a_dhv[j] = dh_v
            a_dhw[j] = dh_w
            a_dr[j] = t_r
            a_dl[j] = t_l
    else:

        def record(j: int) -> None:
            pass

    return compute, record
