"""The parts of a control step every compiled plant's loop shares (:mod:`wmr.kernel.loop`,
:mod:`wmr.kernel.mujoco_loop`): the reference and the pose error the controller is given, and
the recording of the loop's and the controller's signals (:mod:`wmr.loop`'s order); and
:func:`measure_all`, the measurement of every run for a batch controller outside the kernel
(:class:`wmr.api.BatchMeasurement`'s rows)."""

from __future__ import annotations

import math

import numpy as np

from wmr.kernel.geometry import arc_step, pose_error
from wmr.kernel.jit import njit

#: The rows of a batch measurement (:class:`wmr.api.BatchMeasurement`), one column per run:
#: the measured state, then the velocity mode's reference, then the trajectory mode's.
MEASURED = (
    "v",
    "omega",
    "x",
    "y",
    "theta",
    "wheel_speed_r",
    "wheel_speed_l",
    "tau_r_applied",
    "tau_l_applied",
    "v_ref",
    "omega_ref",
    "v_ref_rate",
    "omega_ref_rate",
    "x_r",
    "y_r",
    "theta_r",
    "v_r",
    "omega_r",
    "x_e",
    "y_e",
    "theta_e",
)
#: The rows of the reference array (:func:`wmr.kernel.pack.references`): velocity mode ``(v,
#: omega, v_rate, omega_rate)``; trajectory mode the circle ``(x0, y0, theta0, v_r, omega_r)``,
#: then (both modes) the run's row of the reference table (-1: none, the closed form).
N_REF = 6
REF_TABLE = 5
#: The columns of a reference table's step: ``(x_r, y_r, theta_r, v_r, omega_r)``.
N_REF_TABLE = 5

#: The rows of the plant state a measurement reads (the ``rows`` of :func:`measure_all`).
STATE_ROWS = ("x", "y", "theta", "v", "omega", "wheel_speed_r", "wheel_speed_l", "ta_r", "ta_l")


@njit(inline="always")
def reference(traj, ref, rtab, i, k, t, x, y, th):
    """Run ``i``'s reference at step ``k``, time ``t`` [s], for the pose ``(x, y, th)``:
    ``(m1, .., m5, x_r, y_r, th_r, x_e, y_e, th_e)``, the controller's ``m1..m5``
    (:func:`wmr.kernel.controller.control`) then the reference pose and the pose error of eq. 32
    (zero in velocity mode). A trajectory whose speeds vary (``ref[REF_TABLE, i] >= 0``) is
    read from its table ``rtab[ref[REF_TABLE, i], k]`` (:func:`wmr.kernel.pack.references`);
    the circle is stepped in closed form."""
    if traj:
        row = ref[REF_TABLE, i]
        if row >= 0.0:
            tab = rtab[np.int64(row), k]
            x_r = tab[0]
            y_r = tab[1]
            th_r = tab[2]
            v_r = tab[3]
            w_r = tab[4]
        else:
            v_r = ref[3, i]
            w_r = ref[4, i]
            x_r, y_r, th_r = arc_step(ref[0, i], ref[1, i], ref[2, i], v_r * t, w_r * t)
        x_e, y_e, th_e = pose_error(x, y, th, x_r, y_r, th_r)
        return x_e, y_e, th_e, v_r, w_r, x_r, y_r, th_r, x_e, y_e, th_e
    m3 = ref[2, i]
    m4 = ref[3, i]
    return ref[0, i] + m3 * t, ref[1, i] + m4 * t, m3, m4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(inline="always")
def delayed(delay, ring, i, k, u_r, u_l):
    """The torques run ``i``'s wheels get at step ``k`` for the commands ``u_r, u_l`` [N m]:
    with an actuator delay of ``delay[i]`` steps the command of step ``k - delay[i]`` (0 before
    then), kept in ``ring[:, k % delay[i], i]`` (the last ``delay[i]`` commands); else these."""
    d = delay[i]
    if d == 0:
        return u_r, u_l
    slot = k % d
    a_r = ring[0, slot, i]
    a_l = ring[1, slot, i]
    ring[0, slot, i] = u_r
    ring[1, slot, i] = u_l
    return a_r, a_l


@njit(inline="always")
def record(
    out,
    j,
    t,
    x,
    y,
    th,
    v,
    w,
    tau_r,
    tau_l,
    u_r,
    u_l,
    d_v,
    d_w,
    traj,
    ref_pose,
    err,
    noisy,
    v_m,
    w_m,
    base_noise,
    base_ctrl,
    n_ctrl,
    s,
    i,
):
    """Sample ``j`` of the kept run ``i`` into its rows ``out``: the loop's signals (the
    plant's ``v, w``; ``u``: the applied torques), in trajectory mode ``ref_pose`` and ``err``
    (3-tuples), with noise what the controller measured ``v_m, w_m``, then the first
    ``n_ctrl`` rows of the controller's state ``s`` from row ``base_ctrl``."""
    out[0, j] = t
    out[1, j] = x
    out[2, j] = y
    out[3, j] = th
    out[4, j] = v
    out[5, j] = w
    out[6, j] = tau_r
    out[7, j] = tau_l
    out[8, j] = u_r
    out[9, j] = u_l
    out[10, j] = d_v
    out[11, j] = d_w
    if traj:
        out[12, j] = ref_pose[0]
        out[13, j] = ref_pose[1]
        out[14, j] = ref_pose[2]
        out[15, j] = err[0]
        out[16, j] = err[1]
        out[17, j] = err[2]
    if noisy:
        out[base_noise, j] = v_m
        out[base_noise + 1, j] = w_m
    for row in range(n_ctrl):
        out[base_ctrl + row, j] = s[row, i]


@njit
def measure_all(k, dt, traj, noisy, ref, rtab, noise, k0, st, rows, out) -> None:
    """Control step ``k``'s measurement of every run into the :data:`MEASURED` rows of ``out``:
    the plant's state ``st`` (its rows ``rows``, in :data:`STATE_ROWS` order) with the noise
    of step ``k`` (``noise[i, k - k0]``, read when ``noisy``) on ``v, omega``, and the
    reference and pose error as :func:`reference` gives them to the built-in controller (the
    other mode's rows NaN, as a single run's :class:`wmr.api.Measurement`)."""
    t = k * dt
    nan = math.nan
    for i in range(st.shape[1]):
        v = st[rows[3], i]
        w = st[rows[4], i]
        if noisy:
            v += noise[i, k - k0, 0]
            w += noise[i, k - k0, 1]
        x = st[rows[0], i]
        y = st[rows[1], i]
        th = st[rows[2], i]
        m1, m2, m3, m4, m5, x_r, y_r, th_r, x_e, y_e, th_e = reference(
            traj, ref, rtab, i, k, t, x, y, th
        )
        out[0, i] = v
        out[1, i] = w
        out[2, i] = x
        out[3, i] = y
        out[4, i] = th
        out[5, i] = st[rows[5], i]
        out[6, i] = st[rows[6], i]
        out[7, i] = st[rows[7], i]
        out[8, i] = st[rows[8], i]
        if traj:
            for row in range(9, 13):
                out[row, i] = nan
            out[13, i] = x_r
            out[14, i] = y_r
            out[15, i] = th_r
            out[16, i] = m4
            out[17, i] = m5
            out[18, i] = x_e
            out[19, i] = y_e
            out[20, i] = th_e
        else:
            out[9, i] = m1
            out[10, i] = m2
            out[11, i] = m3
            out[12, i] = m4
            for row in range(13, 21):
                out[row, i] = nan
