"""Continuous-time reference: the whole closed loop as one ODE, solved by ``solve_ivp``.

This is the loop of :mod:`wmr.loop` with the controller, the observer and the kinematic law in
continuous time, on the ideal model, integrated at tight tolerance. It exists to check the 1 kHz
sampled-data loop: the two must agree to O(dt). The plant is the true robot; the controller,
its observer and its wheel-torque map use the scenario's nominal model (``[nominal]``, the robot
itself unless set), exactly as in the sampled loop. Observers: ``dob`` (``xi' = gamma (tau +
gamma m e' - xi)``), ``eso`` and ``none``; time-delay estimation has no continuous counterpart
(it is the ``gamma -> inf`` limit) and is refused.

State: ``[x, y, theta, v, omega, e_v, e_w, o_v..., o_w...]`` with the observer states last.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from wmr.control.laws import make_law
from wmr.dynamics import channel_to_wheel, pose_error, wheel_to_channel
from wmr.errors import ConfigError
from wmr.loop import initial_pose
from wmr.scenario import Scenario
from wmr.scenario.disturbances import split_channels
from wmr.scenario.params import RobotParams
from wmr.trace import BASE_SIGNALS, TRAJECTORY_SIGNALS, Trace


def solve(
    scenario: Scenario,
    robot: RobotParams,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> Trace:
    """Solve the continuous closed loop of ``scenario`` on the ideal model ``robot`` (the true
    robot; the controller believes ``scenario.nominal.of(robot)``).

    Returns a :class:`Trace` with the same signal names as :func:`wmr.loop.run` at ``t_eval``
    (default: the discrete loop's record times). ``max_step`` resolves the fastest disturbance
    (20 samples per period) so the adaptive solver cannot step over it.
    """
    sc = scenario
    if sc.events or sc.noise.active:
        raise ConfigError(
            "scenario: the continuous reference models neither payload events nor "
            "measurement noise; remove [[event]] and [noise]"
        )
    kind = sc.observer.kind
    if kind not in ("dob", "none", "eso"):
        raise ConfigError(
            f"observer.kind: {kind!r} has no continuous-time form; use dob, eso or none"
        )
    m = robot.inertia  # the plant's
    believed = sc.nominal.of(robot)
    mn = believed.inertia  # the controller's and its observer's
    rn, Rn = believed.r, believed.R
    kp, kd = sc.gains.kp, sc.gains.kd
    sig = split_channels(sc.disturbances)
    traj = sc.mode == "trajectory"
    if traj:
        law = make_law(sc.tracking)
        ref_pose = sc.reference.pose
        ref_motion = sc.reference.motion  # v_r, omega_r vary along all but the circle
    gamma = sc.observer.gamma
    wo = sc.observer.eso_bandwidth
    n_obs = {"dob": 1, "eso": 2, "none": 0}[kind]

    def command(t, x):
        """``(v_d, w_d, pose_error)`` at time ``t`` and state ``x``."""
        if traj:
            x_r, y_r, th_r, v_r, w_r = ref_motion(t)
            pe = pose_error(x[0], x[1], x[2], x_r, y_r, th_r)
            return (*law(*pe, v_r, w_r), pe)
        vd, wd, _, _ = sc.reference.at(t)
        return vd, wd, None

    def forces(t, x):
        """Per-channel ``(de, tau, delta_hat)`` and the command, at ``(t, x)``."""
        vd, wd, pe = command(t, x)
        de = (x[3] - vd, x[4] - wd)
        out = []
        for i in range(2):
            o = x[7 + n_obs * i : 7 + n_obs * (i + 1)]
            if kind == "dob":
                dh = o[0] - gamma[i] * mn[i] * de[i]
            elif kind == "eso":
                dh = o[1]
            else:
                dh = 0.0
            tau = dh - (kp[i] * x[5 + i] + kd[i] * de[i])
            out.append((de[i], tau, dh))
        return out, (vd, wd, pe)

    def rhs(t, x):
        ch, _ = forces(t, x)
        # the controller's channel forces, through its wheel-torque map (nominal r, R), act on
        # the robot through the true one
        applied = wheel_to_channel(*channel_to_wheel(ch[0][1], ch[1][1], rn, Rn), robot.r, robot.R)
        dx = np.empty_like(x)
        th = x[2]
        dx[0] = x[3] * math.cos(th)
        dx[1] = x[3] * math.sin(th)
        dx[2] = x[4]
        for i in range(2):
            de, tau, dh = ch[i]
            dx[3 + i] = (applied[i] - sig[i].value(t)) / m[i]
            dx[5 + i] = de
            j = 7 + n_obs * i
            if kind == "dob":
                dx[j] = gamma[i] * (tau + gamma[i] * mn[i] * de - x[j])
            elif kind == "eso":
                z1, z2 = x[j], x[j + 1]
                l1, l2 = 2.0 * wo[i], wo[i] ** 2
                dx[j] = (tau - z2) / mn[i] + l1 * (de - z1)
                dx[j + 1] = -mn[i] * l2 * (de - z1)
        return dx

    x0 = np.zeros(7 + 2 * n_obs)
    x0[0:3] = initial_pose(sc)
    x0[3], x0[4] = sc.initial.v, sc.initial.omega
    vd0, wd0, _ = command(0.0, x0)
    for i, de0 in enumerate((x0[3] - vd0, x0[4] - wd0)):
        j = 7 + n_obs * i
        if kind == "dob":
            x0[j] = gamma[i] * mn[i] * de0  # delta_hat(0) = 0
        elif kind == "eso":
            x0[j] = de0
    t_end = sc.steps * sc.control_dt
    if t_eval is None:
        t_eval = np.arange(0, sc.steps + 1, sc.record_every) * sc.control_dt
    freqs = [s.frequency_hz for s in sc.disturbances if s.kind == "sinusoid"]
    freqs += [s.f_max_hz for s in sc.disturbances if s.kind == "random"]
    max_step = 1.0 / (20.0 * max(freqs)) if freqs else 0.01
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        x0,
        method="DOP853",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")

    names = BASE_SIGNALS + (TRAJECTORY_SIGNALS if traj else ())
    out = {k: np.zeros(len(sol.t)) for k in names}
    for j, t in enumerate(sol.t):
        x = sol.y[:, j]
        ch, (vd, wd, pe) = forces(t, x)
        (de_v, tau_v, dh_v), (de_w, tau_w, dh_w) = ch
        row = dict(
            t=t,
            x=x[0],
            y=x[1],
            theta=x[2],
            v=x[3],
            omega=x[4],
            v_ref=vd,
            omega_ref=wd,
            e_v=x[5],
            de_v=de_v,
            e_w=x[6],
            de_w=de_w,
            tau_v=tau_v,
            tau_w=tau_w,
            tau_r=channel_to_wheel(tau_v, tau_w, rn, Rn)[0],
            tau_l=channel_to_wheel(tau_v, tau_w, rn, Rn)[1],
            d_v=sig[0].value(t),
            d_w=sig[1].value(t),
            delta_hat_v=dh_v,
            delta_hat_w=dh_w,
        )
        if traj:
            xr, yr, thr = ref_pose(t)
            row.update(x_r=xr, y_r=yr, theta_r=thr, x_e=pe[0], y_e=pe[1], theta_e=pe[2])
            row["delta_v"] = row["delta_w"] = math.nan  # v_c' is not formed here
        else:
            _, _, rv, rw = sc.reference.at(t)
            # as the sampled loop's trace defines it: with the controller's inertia
            row["delta_v"] = row["d_v"] + mn[0] * rv
            row["delta_w"] = row["d_w"] + mn[1] * rw
        for k in names:
            out[k][j] = row[k]
    return Trace(out, {"scenario": sc.name, "plant": "continuous", "rtol": rtol, "atol": atol})
